"""rclpy node of the risk manager (thesis sec. 5.2.2, Fig. 5.3): odometry and the perceived
obstacles in, /supervisor/risk_state out; a thin shell around :mod:`vortex_supervisor.risk`."""
from __future__ import annotations

from vortex_msgs_py import contract as C
from vortex_msgs_py.cdr import odometry_from_cdr
from vortex_msgs_py.convert import clock_msg, pose_array_from_msg, risk_state_msg
from vortex_msgs_py.node import FRAME_PARAMS, VortexNode
from vortex_msgs_py.parameters import Param
from vortex_msgs_py.runtime import run_node

from .risk import RiskManager, RiskParams

#: The heartbeat goes out at most this often, in the stamps of the frames it answers [ns].
HEARTBEAT_PERIOD_NS = 200_000_000

RISK_MANAGER_PARAMS = (
    Param("distance_m", 2.0, "an obstacle closer than this ... [m] (thesis: 2 m)", low=0.05,
          high=50.0),
    Param("half_angle_deg", 20.0, "... within this angle of the surge axis [deg] (thesis: 20) "
          "is a risk", low=1.0, high=180.0),
    Param("clear_s", 3.0, "the zone must be clear this long before normal operation goes on "
          "[s of the node clock]", low=0.0, high=600.0),
    Param("keep_clear_m", 3.0, "... and every obstacle seen, carried on at its velocity, this "
          "far away [m]; 0: only the zone (the thesis)", low=0.0, high=100.0),
    Param("memory_s", 15.0, "how long an obstacle out of view is carried on [s]", low=0.0,
          high=600.0),
    Param("blackout_s", 2.0, "no frame judged for this long (the node stopped, perception "
          "silent): the next one starts a risk handling, left as any other [s of stamps]; a "
          "frame older than this or clear_s by the node clock is not judged (a backlog); 0: "
          "neither",
          low=0.0, high=600.0),
    Param("odometry_timeout_s", 1.0, "obstacles are judged only against odometry at most this "
          "much older than they are [s]", low=0.01, high=60.0),
)


class RiskManagerNode(VortexNode):
    """On each /perception/obstacles message (the camera rate): the obstacles against the
    danger zone of the newest pose; publishes the state (latched) when it changes, and the
    heartbeat (the frame's stamp, at most every 0.2 s of stamps): a risk manager that does not
    answer counts as a risk (docs/health.md)."""

    PARAMS = (*RISK_MANAGER_PARAMS, *FRAME_PARAMS)

    def __init__(self, **kwargs) -> None:
        super().__init__("risk_manager", self.PARAMS, **kwargs)
        p = self.p
        self.core = RiskManager(RiskParams(distance_m=p["distance_m"],
                                           half_angle_deg=p["half_angle_deg"],
                                           clear_s=p["clear_s"], keep_clear_m=p["keep_clear_m"],
                                           memory_s=p["memory_s"],
                                           blackout_s=p["blackout_s"]),
                                log=self.get_logger().info)
        self.timeout_ns = int(p["odometry_timeout_s"] * 1e9)
        self.blackout_ns = int(p["blackout_s"] * 1e9)
        self.backlog_ns = int(max(p["blackout_s"], p["clear_s"]) * 1e9)
        self.odom = None
        self.events = 0                          # times the risk was handled
        self.pub = self.publisher(C.RISK_STATE)
        self.pub_heartbeat = self.publisher(C.RISK_HEARTBEAT)
        self.beat_ns: int | None = None
        self.publish(self.pub, risk_state_msg(self.core.state))
        # best effort (hears a best-effort estimator or perception too; vortex-sil makes them
        # reliable through QoS overrides)
        self.subscribe(C.ODOMETRY, self.on_odometry, raw=True, latest=True)
        self.subscribe(C.PERCEPTION_OBSTACLES, self.on_obstacles, sensor=True)

    def on_odometry(self, msg) -> None:
        odo = self.decode("odometry", odometry_from_cdr, msg, frames=self.frame_ids)
        if odo is not None:
            self.odom = odo

    def on_obstacles(self, msg) -> None:
        got = self.decode("obstacles", pose_array_from_msg, msg, frames=self.frame_ids)
        if got is None:
            return
        t_ns, obstacles = got
        if self.blackout_ns and not self.fresh("obstacles", t_ns, self.backlog_ns):
            # older than clear_s (at least blackout_s) by the node clock: a frame queued while
            # this node did not run (stopped, starved) tells what was, not what is; a backlog
            # judged in fast forward would end a risk before the present (it needs clear_s of
            # clear frames), a lag shorter than that cannot
            return
        if self.beat_ns is None or not 0 <= t_ns - self.beat_ns < HEARTBEAT_PERIOD_NS:
            self.beat_ns = t_ns                  # alive and reading (even without odometry)
            self.publish(self.pub_heartbeat, clock_msg(t_ns))
        odo = self.odom
        if odo is None:
            return
        if abs(t_ns - odo.t_ns) > self.timeout_ns:
            self.reject("obstacles", f"stamp {t_ns / 1e9:.3f} s is not near the newest "
                                     f"odometry's ({odo.t_ns / 1e9:.3f} s)")
            return
        before = self.core.state
        self.core.step(t_ns / 1e9, odo.eta, obstacles)
        if self.core.state != before:
            self.events += self.core.handling
            self.publish(self.pub, risk_state_msg(self.core.state))

    def stats(self) -> dict:
        out = super().stats()
        out["risk_events"] = self.events
        return out


def main(args=None) -> int:
    """Console script ``vortex-risk-manager``."""
    return run_node(RiskManagerNode, "vortex-risk-manager", args)
