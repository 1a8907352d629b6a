"""rclpy node of the backstepping controller (6.15)-(6.22) with depth control and level hold:
odometry + reference -> body wrench, a thin shell around the control cycle of
:mod:`vortex_control.cycle`."""
from __future__ import annotations


import numpy as np

from vortex_msgs_py import contract as C
from vortex_msgs_py.cdr import (control_state_encoder, odometry_from_cdr, reference_from_cdr,
                                wrench_encoder)
from vortex_msgs_py.convert import (DIAG_WARN, ControlState, OdometryState, Reference,
                                    health_from_msg)
from vortex_msgs_py.diagnostics import Status
from vortex_msgs_py.node import FRAME_PARAMS, PAIRING, PAIRING_EXACT, VortexNode
from vortex_msgs_py.operator import OPERATOR_PARAMS, OperatorState
from vortex_msgs_py.parameters import Param
from vortex_msgs_py.runtime import run_node

from .allocation import AllocationSettings, ThrustAllocator
from .backstepping import PathReference
from .cycle import ControlCycle, CycleTuning
from .thruster_health import FaultTolerantAllocator
from .thrust_allocator_node import ALLOCATION_SETTING_PARAMS
from .vehicle import load_vehicle

#: How many unmatched odometry / reference messages the controller keeps while pairing them.
PAIR_BUFFER = 50

CONTROLLER_PARAMS = (
    Param("vehicle_file", "vehicle.yaml", "vehicle description (M, D, thrusters); a path or a "
          "name in the package's config/"),
    Param("K1", [0.5, 0.5, 1.0], "diag K1 of the virtual control (6.16) [1/s]", low=1e-6,
          high=1e3, length=3, tunable=True),
    Param("K2", [20.0, 20.0, 4.0], "diag K2 of the control law (6.22) [N s/m, N s/m, N m s/rad]",
          low=1e-6, high=1e4, length=3, tunable=True),
    Param("kappa", 0.5, "Young's-inequality weight of (6.22)", low=1e-6, high=1e3, tunable=True),
    Param("Ki", [0.0, 0.0, 0.0], "integral gain on xi = int z2 dt (6.21); 0 = PD", low=0.0,
          high=1e4, length=3, tunable=True),
    Param("xi_max", [2.0, 2.0, 0.5], "anti-windup bound on |xi| [m, m, rad]", low=1e-6, high=1e3,
          length=3, tunable=True),
    Param("depth_omega_ref", 0.6, "depth reference-model natural frequency [rad/s]", low=1e-3,
          high=100.0),
    Param("depth_zeta_ref", 1.0, "depth reference-model relative damping", low=1e-3, high=10.0),
    Param("depth_Kp", 60.0, "depth P gain [N/m]", low=0.0, high=1e4, tunable=True),
    Param("depth_Ki", 6.0, "depth I gain [N/(m s)]", low=0.0, high=1e4, tunable=True),
    Param("depth_Kd", 50.0, "depth D gain [N s/m]", low=0.0, high=1e4, tunable=True),
    Param("roll_Kp", 10.0, "roll level-hold P gain [N m/rad]", low=0.0, high=1e4, tunable=True),
    Param("roll_Kd", 4.0, "roll level-hold D gain [N m s/rad]", low=0.0, high=1e4, tunable=True),
    Param("pitch_Kp", 10.0, "pitch level-hold P gain [N m/rad]", low=0.0, high=1e4, tunable=True),
    Param("pitch_Kd", 4.0, "pitch level-hold D gain [N m s/rad]", low=0.0, high=1e4, tunable=True),
    Param("lag_compensation_s", 0.4, "T_lag of the lead (1 + T_lag s)/(1 + T_f s) on the wrench "
          "[s]; 0 = off", low=0.0, high=5.0),
    Param("lag_filter_s", 0.1, "T_f of the lead filter [s]", low=1e-3, high=5.0),
    Param("control_period_s", 0.02, "control period of the depth model and lead filter [s] "
          "(the odometry period)", low=1e-3, high=1.0),
    Param("odometry_timeout_s", 0.5, "odometry and references further than this from the node "
          "clock (older, or ahead) are rejected [s]", low=0.001, high=60.0),
    PAIRING,
    # the thrust allocator's settings (config/tuning.yaml gives both nodes the same): the lead
    # filter acts on the wrench that allocator attains
    *ALLOCATION_SETTING_PARAMS,
)


class ControllerNode(VortexNode):
    """/odometry + /guidance/reference -> /control/wrench (+ /control/state): the standard
    inputs, so any guidance (a team's LOS, a teleop DP, a test publisher) drives it with a
    reference of its own (:data:`~vortex_msgs_py.convert.REFERENCE_NAMES`) beside the vehicle's
    odometry.

    ``pairing: exact`` (lockstep SIL): the two inputs are paired by stamp (guidance stamps each
    reference with the odometry it answers), so the wrench of step k uses exactly eta_k, nu_k
    and the reference computed from them, as in the in-process loop; a resent step is answered
    again. ``pairing: newest`` (the robot): each fresh reference is answered at once with the
    newest fresh odometry (normally the one it answers), so a lost reference or odometry costs
    one step, never a stall. The integral state xi (6.21) is integrated between stamps.

    The lead filter acts on the wrench the thrusters can deliver (:mod:`.lead`): the node keeps
    a copy of the allocator with the allocator's settings and the health /thrusters/health
    reports, so after a thruster failure it compensates the lag of what is still attainable.

    While the kill switch is on or the operation mode is not AUTONOMOUS the controller commands
    nothing (in MANUAL an operator's tool publishes /control/wrench) and integrates nothing; it
    starts again from the next pair after that, with no integration over the pause. (With
    ``pairing: exact``, lockstep SIL, a stop by kill switch or OFF answers each step with a zero
    wrench, so that the simulation goes on; MANUAL has no place in a lockstep run.)
    """

    PARAMS = (*CONTROLLER_PARAMS, *FRAME_PARAMS, *OPERATOR_PARAMS)

    def __init__(self, **kwargs) -> None:
        super().__init__("controller", self.PARAMS, **kwargs)
        self.updater.add("commanding", self.check_commanding)
        p = self.p
        vehicle = load_vehicle(p["vehicle_file"])
        self.cycle = ControlCycle.from_params(p, vehicle, self.model_allocator(vehicle, p))
        self.timeout_ns = int(p["odometry_timeout_s"] * 1e9)
        self.exact = p["pairing"] == PAIRING_EXACT
        self.odom: dict[int, OdometryState] = {}
        self.refs: dict[int, np.ndarray] = {}
        self.newest_odom: OdometryState | None = None    # pairing newest
        self.last = None                                  # (t_ns, ControlOutput)
        self.last_wrench = b""                            # ... and its wrench message
        self.pub_wrench = self.publisher(C.WRENCH)
        self.pub_state = self.publisher(C.CONTROL_STATE)
        self.encode_wrench = wrench_encoder(self.frame_ids).encode
        self.encode_state = control_state_encoder().encode
        latest = not self.exact
        self.subscribe(C.ODOMETRY, self.on_odometry, raw=True, latest=latest)
        self.subscribe(C.REFERENCE, self.on_reference, raw=True, latest=latest)
        self.subscribe(C.HEALTH, self.on_health)
        self.operator = OperatorState(self)

    def model_allocator(self, vehicle, p) -> FaultTolerantAllocator:
        """The allocator as the thrust allocator node has it (settings; health as reported)."""
        settings = AllocationSettings.from_values(p["dof_weights"], p["thruster_weights"],
                                                  p["priority"])
        self.fta = FaultTolerantAllocator(ThrustAllocator.from_settings(vehicle.thrusters,
                                                                        settings))
        self.m = vehicle.thrusters.count
        return self.fta

    def validate_tuning(self, values: dict, changed: dict) -> CycleTuning:
        """Live tuning: the backstepping gains, the level hold and the depth PID of the new set,
        built (their constructors check it)."""
        return self.cycle.tuning(values)

    def apply_tuning(self, values: dict, changed: dict, staged: CycleTuning) -> None:
        """... swapped in; the states (xi, the depth reference model and its integral, the lead
        filter) carry on."""
        self.cycle.retune(staged)

    def check_commanding(self, stat: Status) -> None:
        """/diagnostics: not commanding (the kill switch, the operation mode)."""
        if self.operator.pause_reason:
            stat.merge_summary(DIAG_WARN, f"not commanding: {self.operator.pause_reason}")

    def on_health(self, msg) -> None:
        rep = self.decode("thruster health", health_from_msg, msg, self.m)
        if rep is not None:
            source, _t_ns, factors = rep
            self.fta.report(source, factors)

    def _newest(self) -> int:
        return self.last[0] if self.last is not None else -1

    def on_clock_jump_back(self, now_ns: int) -> None:
        self.odom.clear()
        self.refs.clear()
        self.newest_odom = None
        self.last = None

    def on_odometry(self, msg) -> None:
        odo = self.decode("odometry", odometry_from_cdr, msg, frames=self.frame_ids)
        if odo is None or not self.fresh("odometry", odo.t_ns, self.timeout_ns):
            return
        if not self.exact:
            if self.newest_odom is not None and odo.t_ns <= self.newest_odom.t_ns:
                self.reject("odometry", f"stamp {odo.t_ns / 1e9:.3f} s not after the last one")
                return
            self.newest_odom = odo
            return
        if odo.t_ns == self._newest():
            return                        # a resent odometry; its reference repeats the answer
        if odo.t_ns < self._newest() or odo.t_ns in self.odom:
            self.reject("odometry", f"stamp {odo.t_ns / 1e9:.3f} s not after the last one")
            return
        self.odom[odo.t_ns] = odo
        self._pair(odo.t_ns)

    def on_reference(self, msg) -> None:
        ref = self.decode("reference", reference_from_cdr, msg, frames=self.frame_ids)
        if ref is None:
            return
        t_ns, values = ref
        if not self.exact:
            self._answer_newest(t_ns, values)
            return
        if not self.fresh("reference", t_ns, self.timeout_ns):
            return                        # (a stamp from the future would pair and lock out)
        if t_ns == self._newest():        # a resent step: the same answer again
            self.publish(self.pub_wrench, self.last_wrench)
            return
        if t_ns < self._newest():
            self.reject("reference", f"stamp {t_ns / 1e9:.3f} s not after the last one")
            return
        self.refs[t_ns] = values
        self._pair(t_ns)

    def _answer_newest(self, t_ns: int, values: np.ndarray) -> None:
        """pairing newest: a fresh reference newer than the last one answered, with the newest
        fresh odometry."""
        if not self.fresh("reference", t_ns, self.timeout_ns):
            return
        if t_ns <= self._newest():
            self.reject("reference", f"stamp {t_ns / 1e9:.3f} s not after the last one")
            return
        odo = self.newest_odom
        if odo is None or not self.fresh("odometry", odo.t_ns, self.timeout_ns):
            self.reject("reference", f"no fresh odometry for the reference at {t_ns / 1e9:.3f} s")
            return
        self.step(odo, values, t_ns)

    def _pair(self, t_ns: int) -> None:
        if t_ns in self.odom and t_ns in self.refs:
            odo, values = self.odom.pop(t_ns), self.refs.pop(t_ns)
            # Everything older can no longer be paired.
            for buf in (self.odom, self.refs):
                for k in [k for k in buf if k < t_ns]:
                    del buf[k]
            self.step(odo, values)
        for buf in (self.odom, self.refs):
            while len(buf) > PAIR_BUFFER:
                del buf[min(buf)]

    def step(self, odo: OdometryState, v: np.ndarray, t_ns: int | None = None) -> None:
        """The wrench for ``odo`` and reference values ``v``, stamped ``t_ns`` (default: the
        odometry's; with pairing newest, the reference's)."""
        t_ns = odo.t_ns if t_ns is None else t_ns
        if not self.operator.autonomous:
            self.last = None                  # nothing integrated over the pause
            if self.exact and self.operator.stop_reason:
                # lockstep SIL: the thrusters are off (kill switch, OFF), but the step is
                # answered, with zero, so the simulated vehicle drifts on instead of the run
                # stalling (in MANUAL the operator's wrench has no step to answer: not here)
                self.publish(self.pub_wrench, self.encode_wrench(t_ns, [0.0] * 6))
                self.answer(t_ns)
            return
        if self.last is not None:
            t_prev, out_prev = self.last
            self.cycle.integrate(out_prev, max(t_ns - t_prev, 0) / 1e9)   # xi (6.21)
        r = Reference.from_values(v)
        ref = PathReference(eta_d=r.eta_d, eta_d_s=r.eta_d_s, eta_d_s2=r.eta_d_s2, v_s=r.v_s,
                            v_s_s=r.v_s_s, v_s_t=r.v_s_t, s_dot=r.s_dot)
        out = self.cycle.step(odo.eta, odo.nu, ref, r.z_d)
        self.last = (t_ns, out)
        self.last_wrench = self.encode_wrench(t_ns, out.tau.tolist())
        self.publish(self.pub_wrench, self.last_wrench)
        self.answer(t_ns)
        c = out.control
        self.publish(self.pub_state, self.encode_state(
            t_ns, ControlState(z1=c.z1, z2=c.z2, xi=self.cycle.xi, zd=out.zd).values()))


def main(args=None) -> int:
    """Console script ``vortex-controller``."""
    return run_node(ControllerNode, "vortex-controller", args)
