"""A stand-in for the mission and control-mode managers: waypoints and depth from a scenario
file, control mode MANEUVER while following, DP once the last waypoint is reached.

The supervisor issue replaces this node with the statechart; the topics stay.
"""
from __future__ import annotations

from vortex_msgs_py import contract as C
from vortex_msgs_py.convert import mode_msg, path_msg, reference_from_cdr, reference_index
from vortex_msgs_py.node import Param, VortexNode, run_node
from vortex_sim.scenario import load_scenario

WAYPOINT_SOURCE_PARAMS = (
    Param("scenario_file", "path_a", "scenario whose waypoints and depth_m are published (a path, "
          "or a name in config/scenarios/)"),
)

_S = reference_index("s")


class WaypointSourceNode(VortexNode):
    """Publishes /guidance/waypoints and /supervisor/control_mode (both latched).

    DP is commanded once the reference has reached the last waypoint: the path variable on
    /guidance/reference is at the end of the path, s = n. (Only the reference is read, one
    message a step; the vehicle trails it by the along-track error, a few cm.)
    """

    def __init__(self, **kwargs) -> None:
        super().__init__("waypoint_source", WAYPOINT_SOURCE_PARAMS, **kwargs)
        sc = load_scenario(self.p["scenario_file"])
        self.waypoints = sc.waypoints
        self.depth = sc.depth
        self.n_segments = len(sc.waypoints) - 1
        self.mode = C.MODE_MANEUVER
        self.pub_wp = self.publisher(C.WAYPOINTS)
        self.pub_mode = self.publisher(C.CONTROL_MODE)
        self.publish(self.pub_wp, path_msg(self.get_clock().now().nanoseconds, self.waypoints,
                                           self.depth))
        self.publish(self.pub_mode, mode_msg(self.mode))
        self.subscribe(C.REFERENCE, self.on_reference, raw=True)
        self.get_logger().info(f"{sc.name}: {len(sc.waypoints)} waypoints at {sc.depth:g} m, "
                               f"control mode {self.mode}")

    def on_reference(self, msg) -> None:
        ref = self.decode("reference", reference_from_cdr, msg)
        if ref is None:
            return
        t_ns, values = ref
        if self.mode == C.MODE_MANEUVER and values[_S] >= self.n_segments - 1e-9:
            self.mode = C.MODE_DP
            self.publish(self.pub_mode, mode_msg(self.mode))
            self.get_logger().info(f"last waypoint reached at t = {t_ns / 1e9:.2f} s: control "
                                   f"mode {self.mode}")


def main(args=None) -> int:
    """Console script ``vortex-waypoint-source``."""
    return run_node(WaypointSourceNode, "vortex-waypoint-source", args)
