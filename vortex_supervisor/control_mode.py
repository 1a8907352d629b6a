"""The control-mode manager (thesis sec. 5.2.2, Fig. 5.4): the control mode (MANEUVER, DP,
RISK_DP) the guidance runs in, from the mission manager's request and the risk manager's state
(no ROS). A risk overrides the mission: RISK_DP until the risk is cleared, then the mission's
request again (the guard ``risk_clear`` of the statechart). Beyond the thesis, the mission may
request EVADE: DP to the setpoint that takes the vehicle out of an obstacle's way, also during
a risk (holding still would wait for the obstacle to arrive).

A risk manager that stops answering is a risk too (docs/health.md): with ``risk_timeout_s`` > 0,
:meth:`ControlModeManager.watch` takes RISK_DP while its heartbeat is older than that (or has
not come yet), until it is heard again."""
from __future__ import annotations

import math
from vortex_common.control_modes import ControlMode, ModeRequest

from .statecharts import MODE_DP, MODE_NAMES, MODE_STATES, MODE_TRANSITIONS, build

#: The mode strings (/supervisor/control_mode) and the events of the same names.
MANEUVER, DP, RISK_DP = ControlMode.MANEUVER, ControlMode.DP, ControlMode.RISK_DP
EVADE = ModeRequest.EVADE


class _Model:
    def __init__(self, manager: "ControlModeManager") -> None:
        self._m = manager

    def risk_clear(self) -> bool:
        # (an evasion leaves RISK_DP for DP during the risk: it is what the risk asks for)
        return not self._m.at_risk or self._m.request == EVADE


class ControlModeManager:
    """Starts in DP (the thesis's initial state: at rest, waiting for a maneuvering task)."""

    def __init__(self, log=None, risk_timeout_s: float = 0.0,
                 min_quiet_wall_s: float = 0.0) -> None:
        """``risk_timeout_s``: the heartbeat's age [s of ``t``] beyond which the risk manager is
        silent (0: not watched); ``min_quiet_wall_s``: ... if nothing arrived for this much
        wall time either (a SIL that runs the clock faster than the wall makes a late process
        look silent; on the robot, where they agree, a floor below the timeout changes
        nothing)."""
        self._log = log or (lambda _line: None)
        self.risk = False
        self.request = DP
        self.risk_timeout_s = float(risk_timeout_s)
        self.min_quiet_wall_s = float(min_quiet_wall_s)
        self.risk_silent = False          # the risk manager's heartbeat is stale
        self._heard_t: float | None = None
        self.model = _Model(self)
        build(self.model, list(MODE_STATES), list(MODE_TRANSITIONS), MODE_DP)

    @property
    def mode(self) -> str:
        """The current mode string."""
        return MODE_NAMES[self.model.state]

    def update(self, request: str | None = None, risk: bool | None = None) -> str:
        """Take a new mission request (MANEUVER or DP) and/or risk state; returns the mode."""
        if request is not None:
            if request not in tuple(ModeRequest):
                raise ValueError(f"mode request: expected {', '.join(ModeRequest)}, got "
                                 f"{request!r}")
            self.request = request
        if risk is not None:
            self.risk = bool(risk)
        want = DP if self.request == EVADE else RISK_DP if self.at_risk else self.request
        if want != self.mode:
            before = self.mode
            getattr(self.model, want)()
            self._log(f"control mode {before} -> {self.mode}")
        return self.mode

    @property
    def at_risk(self) -> bool:
        """A risk handled, or a risk manager not heard within ``risk_timeout_s``."""
        return self.risk or self.risk_silent

    def heartbeat(self, t: float) -> None:
        """The risk manager answered at time ``t`` [s] (the stamp of what it judged)."""
        if self._heard_t is None or t > self._heard_t:
            self._heard_t = t

    def watch(self, t: float, quiet_wall_s: float = math.inf) -> str:
        """At time ``t`` [s]: whether the risk manager has gone silent (or came back); the mode.
        ``quiet_wall_s``: how long nothing has arrived from it in wall time [s]; it counts as
        silent only when that is at least ``min_quiet_wall_s`` too (see the constructor)."""
        if self.risk_timeout_s > 0.0:
            silent = (self._heard_t is None or t - self._heard_t > self.risk_timeout_s) and (
                quiet_wall_s >= self.min_quiet_wall_s)
            if silent != self.risk_silent:
                self.risk_silent = silent
                self._log("risk manager " + (f"silent for more than {self.risk_timeout_s:g} s: "
                                             "counted as a risk" if silent else "heard again"))
        return self.update()
