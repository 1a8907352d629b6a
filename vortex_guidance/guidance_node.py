"""rclpy node of the maneuvering guidance: odometry + path + control mode (+ DP setpoint and
commanded speed) -> the references (6.9), a thin shell around :mod:`vortex_guidance.modes`."""
from __future__ import annotations

import numpy as np

from vortex_common.control_modes import ControlMode
from vortex_msgs_py import contract as C
from vortex_msgs_py.cdr import odometry_from_cdr, reference_encoder, reference_pose_encoder
from vortex_msgs_py.convert import (MessageError, OdometryState, Reference, mode_from_msg,
                                    path_status_msg, segments_from_msg, setpoint_from_msg,
                                    speed_from_msg)
from vortex_msgs_py.diagnostics import Status
from vortex_msgs_py.node import FRAME_PARAMS, PAIRING, PAIRING_EXACT, VortexNode
from vortex_msgs_py.operator import OPERATOR_PARAMS, OperatorState
from vortex_msgs_py.parameters import Param
from vortex_msgs_py.runtime import run_node

from .modes import DpParams, ModeGuidance
from .path import PathError, PathFeed, extends, segment_coefficients
from .speed import SpeedParams

GUIDANCE_PARAMS = (
    Param("u_max", 0.5, "u_d,max, cruise speed along the path (sec. 6.3) [m/s]", low=0.01, high=3.0),
    Param("a_max", 0.2, "u_dot_d,max, acceleration bound of the speed ramps [m/s^2]",
          low=0.001, high=5.0),
    Param("mu", 0.02, "gain of the unit-tangent gradient update law (6.5); 0 = tracking",
          low=0.0, high=10.0),
    Param("ramp_offset_m", 0.05, "start shift of the tanh speed ramp [m]", low=0.0, high=10.0),
    Param("transition_speed_fraction", 1.0, "speed at interior waypoints / u_max (1 = no "
          "slowdown, 0 = full stop)", low=0.0, high=1.0),
    Param("dwell_s", 0.0, "time held at rest at each interior waypoint with a full stop "
          "(transition_speed_fraction 0) [s]", low=0.0, high=3600.0),
    Param("dp_omega", 0.6, "natural frequency of the DP setpoint reference model [rad/s]",
          low=0.01, high=10.0),
    Param("dp_speed_max", 0.25, "fastest horizontal speed of the DP reference [m/s]",
          low=0.01, high=3.0),
    Param("dp_yaw_rate_max", 0.35, "fastest turn of the DP reference [rad/s]", low=0.01,
          high=3.0),
    Param("risk_deceleration", 0.8, "deceleration of the smooth stop in RISK_DP [m/s^2]",
          low=0.01, high=5.0),
    Param("odometry_timeout_s", 0.5, "odometry further than this from the node clock is "
          "rejected (older: stale; ahead: from the future) [s]", low=0.001, high=60.0),
    Param("control_period_s", 0.02, "the odometry period: the step of the DP reference model [s]",
          low=1e-3, high=1.0),
    Param("reference_pose_period_s", 0.1, "/guidance/reference_pose (for display) at the first "
          "reference in each period of this much odometry time [s]; 0 = with every reference",
          low=0.0, high=60.0),
    PAIRING,
)


class GuidanceNode(VortexNode):
    """/odometry + /guidance/segments + /supervisor/control_mode (+ /supervisor/dp_setpoint,
    /supervisor/speed) -> /guidance/reference (+ pose, status).

    One reference per odometry message, stamped with the odometry's stamp (the controller,
    which takes the odometry too, pairs them by stamp in lockstep SIL);
    with ``pairing: exact`` (lockstep SIL) the newest odometry received again is answered again
    with the same reference (older ones are rejected); with ``newest`` (the robot) the
    odometry queue keeps only the newest message. The display pose goes out with the first
    reference of each ``reference_pose_period_s``. The path variable is integrated
    between odometry stamps (6.4): s_{k+1} = s_k + s_dot_k (t_{k+1} - t_k), as the in-process
    loop does with its fixed step (over at most odometry_timeout_s after a gap). The path is
    built a few segments per reference ahead of s (:class:`~vortex_guidance.path.PathFeed`).
    The control mode decides what the reference is (:mod:`vortex_guidance.modes`). Odometry
    that arrives before there is a control mode, or in MANEUVER before the first path, waits
    (the latest one) and is answered as soon as it can be (DP holds the first pose).
    """

    PARAMS = (*GUIDANCE_PARAMS, *FRAME_PARAMS, *OPERATOR_PARAMS)

    def __init__(self, **kwargs) -> None:
        super().__init__("guidance", self.PARAMS, **kwargs)
        self.updater.add("reference", self.check_reference)
        p = self.p
        try:
            self.speed_params = SpeedParams(u_max=p["u_max"], a_max=p["a_max"],
                                            ramp_offset_m=p["ramp_offset_m"],
                                            transition_speed_fraction=p["transition_speed_fraction"],
                                            dwell_s=p["dwell_s"])
        except ValueError as exc:
            raise ValueError(f"bad guidance parameters: {exc}") from None
        self.guidance = ModeGuidance(self.speed_params, p["mu"],
                                     DpParams(omega=p["dp_omega"], speed_max=p["dp_speed_max"],
                                              yaw_rate_max=p["dp_yaw_rate_max"],
                                              risk_deceleration=p["risk_deceleration"]),
                                     dt=p["control_period_s"])
        self.feed: PathFeed | None = None     # the path, built a few segments per answer
        self.generation = -1
        self.mode: str | None = None
        self.pending: OdometryState | None = None
        self.last = None                     # (t_ns, GuidanceOutput) of the last reference
        self.last_ref = b""                  # ... and its message
        self.timeout_ns = int(p["odometry_timeout_s"] * 1e9)
        self.exact = p["pairing"] == PAIRING_EXACT
        self.pub_ref = self.publisher(C.REFERENCE)
        self.encode_ref = reference_encoder(self.frame_ids).encode
        self.encode_pose = reference_pose_encoder(self.frame_ids)
        self.pub_pose = self.publisher(C.REFERENCE_POSE)
        # the display pose at a display rate, not with every reference: at 50 Hz it was one
        # delivery of twelve a step, to a recorder that has the same numbers in the reference
        self.pose_period_ns = max(int(round(p["reference_pose_period_s"] * 1e9)), 1)
        self.pose_tick = -1                  # the period of the last pose published
        self.pub_status = self.publisher(C.PATH_STATUS)
        self.status: str | None = None
        self.subscribe(C.SEGMENTS, self.on_segments)
        self.subscribe(C.CONTROL_MODE, self.on_mode)
        self.subscribe(C.DP_SETPOINT, self.on_setpoint)
        self.subscribe(C.SPEED, self.on_speed)
        self.subscribe(C.ODOMETRY, self.on_odometry, raw=True, latest=not self.exact)
        self.operator = OperatorState(self, self.on_operator)

    def on_clock_jump_back(self, now_ns: int) -> None:
        self.last = None              # the path variable stays where it is; it is not a time
        self.pending = None
        self.pose_tick = -1

    # ----------------------------------------------------------------- inputs
    def on_segments(self, msg) -> None:
        """A path (or the same path grown): checked against its waypoints and lambda (a
        vectorised solve, a millisecond for 1000 segments) instead of rebuilt and compared
        (1000 waypoints held the references up for 1.6 s), then built a few segments per
        reference ahead of s."""
        try:
            seg = segments_from_msg(msg)
            coefficients = segment_coefficients(seg.waypoints, seg.lam)
        except (MessageError, PathError) as exc:
            self.reject("segments", str(exc))
            return
        # The coefficients on the wire must be those of the waypoints and lambda (the same
        # core, bit for bit), else the generator and we disagree on the path.
        scale = 1.0 + float(np.abs(seg.coefficients).max())
        if not np.allclose(coefficients, seg.coefficients, rtol=0.0, atol=1e-9 * scale):
            self.reject("segments", "coefficients do not match the waypoints and lambda")
            return
        feed = self.feed
        if (feed is not None and seg.generation == self.generation
                and seg.lam == feed.path.lam and extends(feed, seg.waypoints)):
            feed.append(seg.waypoints[len(feed.waypoints):])   # the path grew: keep s
        else:
            self.feed = PathFeed(seg.waypoints, seg.lam)
            self.guidance.set_path(self.feed, seg.depth)
        self.generation = seg.generation
        self._answer_pending()

    def on_mode(self, msg) -> None:
        mode = self.decode("control mode", mode_from_msg, msg)
        if mode is not None:
            self.mode = mode
            if not self.operator.pause_reason:
                self.guidance.set_mode(mode)
            self._answer_pending()

    def on_operator(self) -> None:
        """Kill switch, operation mode OFF or MANUAL: the reference stops on the path as in a
        risk (RISK_DP: the speed assignment ramps down at risk_deceleration), so that it waits
        for the vehicle instead of running away from it; released: the supervisor's mode again
        (bumpless, on the same path)."""
        mode = ControlMode.RISK_DP if self.operator.pause_reason else self.mode
        if mode is not None:
            self.guidance.set_mode(mode)

    def check_reference(self, stat: Status) -> None:
        """/diagnostics: the reference held (the kill switch, the operation mode)."""
        from vortex_msgs_py.convert import DIAG_WARN
        if self.operator.pause_reason:
            stat.merge_summary(DIAG_WARN,
                               f"reference held on the path: {self.operator.pause_reason}")

    def on_setpoint(self, msg) -> None:
        sp = self.decode("DP setpoint", setpoint_from_msg, msg, frames=self.frame_ids)
        if sp is not None:
            x, y, psi, z = sp
            self.guidance.set_setpoint(x, y, psi, z)

    def on_speed(self, msg) -> None:
        u = self.decode("speed", speed_from_msg, msg)
        if u is not None:
            self.guidance.set_speed(u)

    def on_odometry(self, msg) -> None:
        odo = self.decode("odometry", odometry_from_cdr, msg, frames=self.frame_ids)
        if odo is None or not self.fresh("odometry", odo.t_ns, self.timeout_ns):
            return
        if (self.exact and self.last is not None and odo.t_ns == self.last[0]
                and self.pending is None):
            # The same odometry again (the simulator resends its first step until the chain
            # answers): answer again with the same reference, nothing integrated.
            self.publish(self.pub_ref, self.last_ref)
            return
        newest = self.last[0] if self.last is not None else -1
        if self.pending is not None:
            newest = max(newest, self.pending.t_ns)
        if odo.t_ns <= newest:
            self.reject("odometry", f"stamp {odo.t_ns / 1e9:.3f} s not after the last one")
            return
        self.pending = odo
        self._answer_pending()

    # ----------------------------------------------------------------- output
    def _answer_pending(self) -> None:
        odo = self.pending
        g = self.guidance
        if odo is None or self.mode is None or not g.ready:
            return
        self.pending = None
        if self.last is not None:
            t_prev, out_prev = self.last
            # (6.4), forward Euler; after a gap in the odometry (a stall) at most over the
            # timeout, so that the reference does not leap ahead of the vehicle
            g.advance(out_prev, min(odo.t_ns - t_prev, self.timeout_ns) / 1e9)
        x, y, z, _, _, psi = odo.eta.tolist()
        try:
            out = g.reference(np.array([x, y, psi]), z)
        except ValueError as exc:
            self.reject("odometry", str(exc))
            return
        if self.feed is not None and self.feed.refused is not None:
            # (the path generator checked the list: only a foreign publisher's path gets here)
            self.reject("segments", f"{self.feed.refused}; the path ends before it")
            self.feed.refused = None
        self.last = (odo.t_ns, out)
        r = out.ref
        values = Reference(eta_d=r.eta_d, eta_d_s=r.eta_d_s, eta_d_s2=r.eta_d_s2, v_s=r.v_s,
                           v_s_s=r.v_s_s, v_s_t=r.v_s_t, s_dot=r.s_dot, z_d=out.z_d, s=out.s,
                           u_d=out.u_d, omega=out.omega).values()
        self.last_ref = self.encode_ref(odo.t_ns, values)
        self.publish(self.pub_ref, self.last_ref)
        self.answer(odo.t_ns)
        tick = odo.t_ns // self.pose_period_ns
        if tick != self.pose_tick:
            self.pose_tick = tick
            xd, yd, psid = r.eta_d.tolist()
            self.publish(self.pub_pose, self.encode_pose(odo.t_ns, xd, yd, out.z_d, psid))
        status = C.PATH_FINISHED if out.finished else C.PATH_FOLLOWING
        if status != self.status:
            self.status = status
            self.publish(self.pub_status, path_status_msg(status))
            self.get_logger().info(f"path {status.lower()} at t = {odo.t_ns / 1e9:.2f} s "
                                   f"(s = {out.s:.3f})")


def main(args=None) -> int:
    """Console script ``vortex-guidance``."""
    return run_node(GuidanceNode, "vortex-guidance", args)
