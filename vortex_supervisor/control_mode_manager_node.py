"""rclpy node of the control-mode manager (thesis sec. 5.2.2, Fig. 5.4): the mission's mode
request and the risk state in, /supervisor/control_mode out; a thin shell around
:mod:`vortex_supervisor.control_mode`."""
from __future__ import annotations

import math
import time

from vortex_msgs_py import contract as C
from vortex_msgs_py.convert import DIAG_ERROR, mode_msg, mode_request_from_msg, risk_state_from_msg, stamp_ns
from vortex_msgs_py.diagnostics import Status
from vortex_msgs_py.node import VortexNode
from vortex_msgs_py.parameters import Param
from vortex_msgs_py.runtime import run_node

from .control_mode import ControlModeManager


CONTROL_MODE_MANAGER_PARAMS = (
    Param("risk_timeout_s", 1.0, "a risk manager whose heartbeat is older than this counts as a "
          "risk (RISK_DP) until it is heard again [s of the node clock]; 0 = not watched "
          "(keep it the mission file's health.risk_manager_silent.after_s)", low=0.0,
          high=60.0),
    Param("risk_quiet_wall_s", 0.5, "... and nothing arrived from it for this long [s wall]: "
          "a SIL whose clock runs 5x faster than the wall makes a process 0.2 s late look 1 s "
          "silent; on the robot a floor below risk_timeout_s changes nothing", low=0.0,
          high=60.0),
)
#: How often the heartbeat's age is looked at [s of the node clock].
WATCH_PERIOD_S = 0.1


class ControlModeManagerNode(VortexNode):
    """Publishes the control mode (latched) whenever it changes, from the first mode request on
    (before it the mode is not known to anyone: the guidance waits); a silent risk manager
    counts as a risk."""

    PARAMS = CONTROL_MODE_MANAGER_PARAMS

    def __init__(self, **kwargs) -> None:
        super().__init__("control_mode_manager", self.PARAMS, **kwargs)
        self.updater.add("risk manager", self.check_risk_manager)
        self.core = ControlModeManager(log=self.get_logger().info,
                                       risk_timeout_s=self.p["risk_timeout_s"],
                                       min_quiet_wall_s=self.p["risk_quiet_wall_s"])
        self.beat_wall: float | None = None
        self.requested = False
        self.published_mode: str | None = None
        self.pub = self.publisher(C.CONTROL_MODE)
        self.subscribe(C.MODE_REQUEST, self.on_request)
        self.subscribe(C.RISK_STATE, self.on_risk)
        self.subscribe(C.RISK_HEARTBEAT, self.on_heartbeat, sensor=True)
        if self.p["risk_timeout_s"] > 0.0:
            self.create_timer(WATCH_PERIOD_S, self.on_watch)

    def on_heartbeat(self, msg) -> None:
        self.beat_wall = time.monotonic()
        self.core.heartbeat(stamp_ns(msg.clock) / 1e9)

    def on_watch(self) -> None:
        silent = self.core.risk_silent
        quiet = math.inf if self.beat_wall is None else time.monotonic() - self.beat_wall
        self._publish(self.core.watch(self.now_ns() / 1e9, quiet))
        if self.core.risk_silent != silent:
            self.updater.force_update()         # at once, not at the next second of wall time

    def check_risk_manager(self, stat: Status) -> None:
        """/diagnostics: the risk manager silent."""
        if self.core.risk_silent:
            stat.merge_summary(DIAG_ERROR, f"risk manager silent for more than "
                               f"{self.core.risk_timeout_s:g} s: counted as a risk (RISK_DP)")

    def on_request(self, msg) -> None:
        mode = self.decode("mode request", mode_request_from_msg, msg)
        if mode is not None:
            self.requested = True
            self._publish(self.core.update(request=mode))

    def on_risk(self, msg) -> None:
        state = self.decode("risk state", risk_state_from_msg, msg)
        if state is not None:
            self._publish(self.core.update(risk=state == C.RISK_HANDLING))

    def _publish(self, mode: str) -> None:
        if self.requested and mode != self.published_mode:
            self.published_mode = mode
            self.publish(self.pub, mode_msg(mode))


def main(args=None) -> int:
    """Console script ``vortex-control-mode-manager``."""
    return run_node(ControlModeManagerNode, "vortex-control-mode-manager", args)
