"""rclpy node of the path generator: waypoints -> the stepwise C3 path (6.1)-(6.3), a thin
shell around :mod:`vortex_guidance.path`; topics and conversions come from :mod:`vortex_msgs_py`."""
from __future__ import annotations

import numpy as np

from vortex_msgs_py import contract as C
from vortex_msgs_py.convert import PathSegments, path_msg, segments_msg, waypoints_from_msg
from vortex_msgs_py.node import FRAME_PARAMS, VortexNode
from vortex_msgs_py.parameters import Param
from vortex_msgs_py.runtime import run_node

from .path import PathError, check_waypoints, extends, sample_positions

#: At most this many points in the displayed /guidance/path (fewer samples per segment for a
#: long waypoint list: the message's cost grows with its points).
MAX_DISPLAY_POINTS = 5000

PATH_GENERATOR_PARAMS = (
    Param("lambda", 0.35, "tangent length at the waypoints, lambda of sec. 6.1.2 [m]",
          low=1e-3, high=100.0, tunable=True),
    Param("samples_per_segment", 50, "points per segment of the displayed /guidance/path",
          low=2, high=10000),
)


class PathGeneratorNode(VortexNode):
    """/guidance/waypoints -> /guidance/segments (the C3 path) and /guidance/path (sampled).

    A waypoint list that extends the current one grows the path segment by segment (the
    thesis's stepwise generation: earlier segments never change); any other list replaces the
    path (a new ``generation``). A list the path cannot take (non-finite, duplicate
    waypoint, a reversal the heading is undefined for) is rejected whole and the path kept.
    Only the coefficients are computed here (vectorised); the guidance builds the tables it needs a few segments at a time.
    """

    PARAMS = (*PATH_GENERATOR_PARAMS, *FRAME_PARAMS)

    def __init__(self, **kwargs) -> None:
        super().__init__("path_generator", self.PARAMS, **kwargs)
        self.waypoints: np.ndarray | None = None
        self.coefficients = np.zeros((0, 8, 2))
        self.depth = 0.0
        self.generation = 0
        self.path_lambda = self.p["lambda"]          # the lambda of the current path
        self.pub_segments = self.publisher(C.SEGMENTS)
        self.pub_path = self.publisher(C.PATH)
        self.subscribe(C.WAYPOINTS, self.on_waypoints)

    def validate_tuning(self, values: dict, changed: dict) -> None:
        """Live tuning of lambda: checked on the current waypoints by the core (a lambda their
        path cannot take is refused); it shapes the next new path (a path that grows keeps the
        lambda it was built with, so that its segments stay one path)."""
        if self.waypoints is not None and len(self.waypoints) >= 2:
            check_waypoints(self.waypoints, values["lambda"])       # PathError: a ValueError

    def on_waypoints(self, msg) -> None:
        decoded = self.decode("waypoints", waypoints_from_msg, msg, frames=self.frame_ids)
        if decoded is None:
            return
        wp, depth = decoded
        old = self.waypoints
        grows = depth == self.depth and extends(old, wp)
        if grows and len(wp) == len(old):
            return                                   # the same list again: nothing to do
        if grows:
            wp = np.vstack([old, wp[len(old):]])     # the earlier segments stay as they are
        try:
            # The whole list is checked (vectorised) before anything changes, so that a bad
            # waypoint leaves the old path as it was; when the list grows only the new segments
            # need their tangents checked, and the earlier ones come out bit-identical (each
            # segment depends only on the waypoints up to it).
            lam = self.path_lambda if grows else self.p["lambda"]
            coefficients = check_waypoints(wp, lam, from_segment=len(old) - 1 if grows else 0)
        except PathError as exc:
            self.reject("waypoints", str(exc))
            return
        if not grows:
            self.generation += 1
            self.path_lambda = lam
        self.waypoints, self.coefficients, self.depth = wp, coefficients, depth
        self.publish_path()

    def publish_path(self) -> None:
        n = len(self.coefficients)
        self.publish(self.pub_segments, segments_msg(PathSegments(
            self.generation, self.path_lambda, self.depth, self.waypoints, self.coefficients)))
        per = max(2, min(self.p["samples_per_segment"], MAX_DISPLAY_POINTS // n + 1))
        th = np.linspace(0.0, 1.0, per)
        p, psi = sample_positions(self.coefficients, th)
        # segments join at the waypoints: the first point of each but the first is a repeat
        pts = np.vstack([p[0], p[1:, 1:].reshape(-1, 2)])
        heading = np.concatenate([psi[0], psi[1:, 1:].ravel()])
        self.publish(self.pub_path, path_msg(self.now_ns(), pts, self.depth, heading,
                                             frames=self.frame_ids))
        length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
        self.get_logger().info(f"path generation {self.generation}: {n} segments, about "
                               f"{length:.2f} m, depth {self.depth:g} m")


def main(args=None) -> int:
    """Console script ``vortex-path-generator``."""
    return run_node(PathGeneratorNode, "vortex-path-generator", args)
