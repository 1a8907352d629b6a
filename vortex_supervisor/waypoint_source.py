"""A stand-in for the mission and control-mode managers: waypoints and depth from a scenario
file, control mode MANEUVER while following, DP once the last waypoint is reached.

The supervisor issue replaces this node with the statechart; the topics stay.
"""
from __future__ import annotations

import numpy as np

from vortex_msgs_py import contract as C
from vortex_msgs_py.convert import (MessageError, mode_msg, odometry_from_cdr, path_msg,
                                    reference_from_cdr, reference_index)
from vortex_msgs_py.node import Param, VortexNode, run_node
from vortex_sim.scenario import load_scenario

WAYPOINT_SOURCE_PARAMS = (
    Param("scenario_file", "path_a", "scenario whose waypoints and depth_m are published (a path, "
          "or a name in config/scenarios/)"),
    Param("acceptance_radius_m", 1.0, "the last waypoint counts as reached when the path variable "
          "is at the end of the path and the vehicle is this close to it [m]", low=0.01, high=100.0),
)

_S = reference_index("s")


class WaypointSourceNode(VortexNode):
    """Publishes /guidance/waypoints and /supervisor/control_mode (both latched).

    DP is commanded when the reference has reached the end of the path (s = n on
    /guidance/reference) and the vehicle is within ``acceptance_radius_m`` of the last waypoint,
    both at the same stamp (the reference answers the odometry of its stamp), so the decision
    does not depend on which of the two messages arrives first.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__("waypoint_source", WAYPOINT_SOURCE_PARAMS, **kwargs)
        sc = load_scenario(self.p["scenario_file"])
        self.waypoints = sc.waypoints
        self.depth = sc.depth
        self.n_segments = len(sc.waypoints) - 1
        self.radius = self.p["acceptance_radius_m"]
        self.s_at: dict[int, float] = {}          # path variable by stamp
        self.xy_at: dict[int, np.ndarray] = {}    # vehicle position by stamp
        self.mode = C.MODE_MANEUVER
        self.pub_wp = self.publisher(C.WAYPOINTS)
        self.pub_mode = self.publisher(C.CONTROL_MODE)
        self.publish(self.pub_wp, path_msg(self.get_clock().now().nanoseconds, self.waypoints,
                                           self.depth))
        self.publish(self.pub_mode, mode_msg(self.mode))
        self.subscribe(C.REFERENCE, self.on_reference, raw=True)
        self.subscribe(C.ODOMETRY, self.on_odometry, raw=True)
        self.get_logger().info(f"{sc.name}: {len(sc.waypoints)} waypoints at {sc.depth:g} m, "
                               f"control mode {self.mode}")

    def on_reference(self, msg) -> None:
        try:
            t_ns, values = reference_from_cdr(msg)
        except MessageError as exc:
            self.reject("reference", str(exc))
            return
        self.s_at[t_ns] = float(values[_S])
        self._decide(t_ns)

    def on_odometry(self, msg) -> None:
        try:
            odo = odometry_from_cdr(msg)
        except MessageError as exc:
            self.reject("odometry", str(exc))
            return
        self.xy_at[odo.t_ns] = odo.eta[:2]
        self._decide(odo.t_ns)

    def _decide(self, t_ns: int) -> None:
        if t_ns not in self.s_at or t_ns not in self.xy_at:
            for buf in (self.s_at, self.xy_at):          # keep the buffers short
                while len(buf) > 50:
                    del buf[min(buf)]
            return
        s, xy = self.s_at.pop(t_ns), self.xy_at.pop(t_ns)
        if self.mode != C.MODE_MANEUVER or s < self.n_segments - 1e-9:
            return
        d = float(np.hypot(*(xy - self.waypoints[-1])))
        if d <= self.radius:
            self.mode = C.MODE_DP
            self.publish(self.pub_mode, mode_msg(self.mode))
            self.get_logger().info(f"last waypoint reached at t = {t_ns / 1e9:.2f} s "
                                   f"({d:.2f} m): control mode {self.mode}")


def main(args=None) -> int:
    """Console script ``vortex-waypoint-source``."""
    return run_node(WaypointSourceNode, "vortex-waypoint-source", args)

