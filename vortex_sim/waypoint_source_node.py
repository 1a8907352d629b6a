"""A stand-in for the mission and control-mode managers: waypoints and depth from a scenario
file, control mode MANEUVER while following, DP once the last waypoint is reached.

The supervisor issue replaces this node with the statechart; the topics stay.
"""
from __future__ import annotations

from vortex_common.control_modes import ControlMode
from vortex_msgs_py import contract as C
from vortex_msgs_py.convert import mode_msg, path_msg, path_status_from_msg
from vortex_msgs_py.node import FRAME_PARAMS, VortexNode
from vortex_msgs_py.parameters import Param
from vortex_msgs_py.runtime import run_node
from .scenario import load_scenario

WAYPOINT_SOURCE_PARAMS = (
    Param("scenario_file", "path_a", "scenario whose waypoints and depth_m are published (a path, "
          "or a name in config/scenarios/)"),
)

class WaypointSourceNode(VortexNode):
    """Publishes /guidance/waypoints and /supervisor/control_mode (both latched).

    DP is commanded once the guidance reports the path finished on /guidance/status: the
    reference is at the last waypoint (s = n); the vehicle trails it by the along-track error,
    a few cm. (A latched state topic, a message or two a run, rather than the 50 Hz reference.)
    """

    PARAMS = (*WAYPOINT_SOURCE_PARAMS, *FRAME_PARAMS)

    def __init__(self, **kwargs) -> None:
        super().__init__("waypoint_source", self.PARAMS, **kwargs)
        sc = load_scenario(self.p["scenario_file"])
        self.waypoints = sc.waypoints
        self.depth = sc.depth
        self.mode = ControlMode.MANEUVER
        self.pub_wp = self.publisher(C.WAYPOINTS)
        self.pub_mode = self.publisher(C.CONTROL_MODE)
        self.publish(self.pub_wp, path_msg(self.get_clock().now().nanoseconds, self.waypoints,
                                           self.depth, frames=self.frame_ids))
        self.publish(self.pub_mode, mode_msg(self.mode))
        self.subscribe(C.PATH_STATUS, self.on_status)
        self.get_logger().info(f"{sc.name}: {len(sc.waypoints)} waypoints at {sc.depth:g} m, "
                               f"control mode {self.mode}")

    def on_status(self, msg) -> None:
        status = self.decode("path status", path_status_from_msg, msg)
        if status == C.PATH_FINISHED and self.mode == ControlMode.MANEUVER:
            self.mode = ControlMode.DP
            self.publish(self.pub_mode, mode_msg(self.mode))
            self.get_logger().info(f"last waypoint reached: control mode {self.mode}")


def main(args=None) -> int:
    """Console script ``vortex-waypoint-source``."""
    return run_node(WaypointSourceNode, "vortex-waypoint-source", args)
