"""The control-mode manager (thesis sec. 5.2.2, Fig. 5.4): the control mode (MANEUVER, DP,
RISK_DP) the guidance runs in, from the mission manager's request and the risk manager's state
(no ROS). A risk overrides the mission: RISK_DP until the risk is cleared, then the mission's
request again (the guard ``risk_clear`` of the statechart). Beyond the thesis, the mission may
request EVADE: DP to the setpoint that takes the vehicle out of an obstacle's way, also during
a risk (holding still would wait for the obstacle to arrive)."""
from __future__ import annotations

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
        return not self._m.risk or self._m.request == EVADE


class ControlModeManager:
    """Starts in DP (the thesis's initial state: at rest, waiting for a maneuvering task)."""

    def __init__(self, log=None) -> None:
        self._log = log or (lambda _line: None)
        self.risk = False
        self.request = DP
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
        want = DP if self.request == EVADE else RISK_DP if self.risk else self.request
        if want != self.mode:
            before = self.mode
            getattr(self.model, want)()
            self._log(f"control mode {before} -> {self.mode}")
        return self.mode
