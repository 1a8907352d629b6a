"""rclpy node of the control-mode manager (thesis sec. 5.2.2, Fig. 5.4): the mission's mode
request and the risk state in, /supervisor/control_mode out; a thin shell around
:mod:`vortex_supervisor.control_mode`."""
from __future__ import annotations

from vortex_msgs_py import contract as C
from vortex_msgs_py.convert import mode_msg, mode_request_from_msg, risk_state_from_msg
from vortex_msgs_py.node import VortexNode, run_node

from .control_mode import ControlModeManager


class ControlModeManagerNode(VortexNode):
    """Publishes the control mode (latched) whenever it changes, from the first mode request on
    (before it the mode is not known to anyone: the guidance waits)."""

    PARAMS = ()

    def __init__(self, **kwargs) -> None:
        super().__init__("control_mode_manager", self.PARAMS, **kwargs)
        self.core = ControlModeManager(log=self.get_logger().info)
        self.requested = False
        self.published_mode: str | None = None
        self.pub = self.publisher(C.CONTROL_MODE)
        self.subscribe(C.MODE_REQUEST, self.on_request)
        self.subscribe(C.RISK_STATE, self.on_risk)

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
