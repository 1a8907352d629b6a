"""rclpy node of the thrust allocator: body wrench -> 8 thruster forces with saturation (sec. 3.3),
weights and priorities, thruster health from /thrusters/health and its own failure detector, and
a zero-thrust watchdog; a thin shell around :mod:`vortex_control.allocation`,
:mod:`.thruster_health` and :mod:`.failure_detector`."""
from __future__ import annotations

import time

from rclpy.clock import Clock, ClockType, JumpThreshold
from rclpy.duration import Duration

from vortex_common.latency import StampRing
from vortex_msgs_py import contract as C
from vortex_msgs_py.cdr import forces_encoder, odometry_from_cdr, wrench_from_cdr
from vortex_msgs_py.convert import DIAG_ERROR, DIAG_WARN, health_from_msg, health_msg
from vortex_msgs_py.diagnostics import Status
from vortex_msgs_py.node import FRAME_PARAMS, INPUT_ERRORS, PAIRING, PAIRING_EXACT, VortexNode
from vortex_msgs_py.operator import OPERATOR_PARAMS, OperatorState
from vortex_msgs_py.parameters import Param
from vortex_msgs_py.runtime import run_node

from .allocation import ThrustAllocator
from .thruster_health import FaultTolerantAllocator
from .vehicle import load_vehicle

#: Publication times the allocator keeps for the latency measurement (vortex-sil, bench): the
#: latest this many (22 minutes at 50 Hz, 1 MB), however long the node runs.
TIMES_KEPT = 65_536
NS = 1_000_000_000
#: The allocation settings; the controller declares them too (its lead filter's model).
ALLOCATION_SETTING_PARAMS = (
    Param("dof_weights", [0.0] * 6, "weight of each DOF's wrench error [1/N, 1/(N m)]; 0 = one "
          "over the DOF's attainable half range; all 1 = the plain 2-norm of sec. 3.3",
          low=0.0, high=1e6, length=6),
    Param("thruster_weights", [1.0] * 8, "c_j of the least-norm objective sum c_j f_j^2, one "
          "per thruster (wear, a weak thruster)", low=1e-6, high=1e6),
    Param("priority", "heave,roll,pitch > yaw > surge,sway", "strict priority levels under "
          "saturation, highest first, every DOF once (surge sway heave roll pitch yaw or X..N); "
          "'none': one weighted problem"),
)
ALLOCATOR_PARAMS = (
    Param("vehicle_file", "vehicle.yaml", "vehicle description (thruster matrix T and limits)"),
    *ALLOCATION_SETTING_PARAMS,
    Param("failure_detection", True, "detect thruster failures nobody reported from the "
          "commanded forces and the odometry, and report them on /thrusters/health"),
    Param("detection_threshold", 0.4, "estimated effectiveness (1 healthy, 0 dead) below which "
          "a thruster has failed", low=0.0, high=1.0),
    Param("detection_confirm_s", 0.4, "... for this long [s]", low=0.0, high=60.0),
    Param("detection_min_force_N", 2.0, "a thruster is judged only while commanded at least "
          "this much [N]", low=0.0, high=1000.0),
    Param("odometry_velocity_noise", [0.005, 0.002], "standard deviation of the odometry's "
          "linear and angular velocity [m/s, rad/s] (the residual noise the detector expects)",
          low=0.0, high=10.0, length=2),
    Param("watchdog_timeout_s", 0.3, "zero thrust when no valid wrench came for this long "
          "(node clock) [s]", low=0.01, high=10.0),
    Param("watchdog_period_s", 0.1, "while the watchdog holds, zeros are republished this often "
          "[s]", low=0.01, high=10.0),
    PAIRING,
)


class ThrustAllocatorNode(VortexNode):
    """/control/wrench -> /thrusters/forces (exact saturated allocation), with thruster health
    and a watchdog.

    Health: every report on /thrusters/health (the simulator's or the vehicle's, an
    operator's) reconfigures the allocator at once, so the next wrench is allocated without
    the failed thruster (well within one control step); a thruster's factor is the smallest
    any source reports. With ``failure_detection`` the node also feeds /odometry and its own
    commands to :class:`~vortex_control.failure_detector.FailureDetector` and reports what it
    finds under its own name (latched until the node restarts).

    The watchdog runs on the node clock: on every update of it in simulation (a jump callback
    of the clock, called from its /clock subscription; so it acts within the timeout of sim
    time however fast the simulation runs) and on a 20 ms steady timer on the robot. When no
    valid wrench arrived for ``watchdog_timeout_s`` it publishes zero forces, then again every
    ``watchdog_period_s`` until wrenches come back. Wrenches with NaN/inf, another frame or a
    stamp further than the timeout from the node clock are rejected and do not feed the
    watchdog; a node clock that jumps back restarts its count.

    Kill switch (or operation mode OFF): zero forces at once, in the kill switch's own
    callback, before anything else; every wrench after it, valid or not, is answered with zeros
    (and zeros repeated every ``watchdog_period_s`` without wrenches) until it is released.
    """

    PARAMS = (*ALLOCATOR_PARAMS, *FRAME_PARAMS, *OPERATOR_PARAMS)

    def __init__(self, **kwargs) -> None:
        super().__init__("thrust_allocator", self.PARAMS, **kwargs)
        self.updater.add("allocation", self.check_allocation)
        p = self.p
        vehicle = load_vehicle(p["vehicle_file"])
        self.fta = FaultTolerantAllocator.from_params(p, vehicle, source=self.get_name())
        self.m = vehicle.thrusters.count
        self.timeout_ns = int(p["watchdog_timeout_s"] * 1e9)
        self.period_ns = int(p["watchdog_period_s"] * 1e9)
        self.last_wrench_ns: int | None = None     # node-clock time of the last valid wrench
        self.holding = False
        self.last_zero_ns = 0
        self.trips = 0
        self.reconfigurations: list[tuple[int, list[float]]] = []   # (node clock ns, health)
        self.detections: list[tuple[int, int]] = []                 # (odometry stamp ns, j)
        self.command_times = StampRing(TIMES_KEPT)   # (wrench stamp, CLOCK_MONOTONIC ns)
        self.pub = self.publisher(C.FORCES)
        self.pub_health = self.publisher(C.HEALTH)
        self.encode_forces = forces_encoder(self.m).encode
        latest = self.p["pairing"] != PAIRING_EXACT
        self.subscribe(C.WRENCH, self.on_wrench, raw=True, latest=latest)
        self.subscribe(C.HEALTH, self.on_health)
        self.subscribe(C.ODOMETRY, self.on_odometry, raw=True, latest=latest)
        # The watchdog on every /clock of simulation: as a jump callback of the node clock,
        # which the clock's own /clock subscription (TimeSource) calls on each update, rather
        # than through a second /clock subscription (one delivery every clock tick fewer).
        self._clock_jumps = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=Duration(nanoseconds=1),
                          min_backward=Duration(nanoseconds=-1), on_clock_change=True),
            post_callback=self._on_clock)
        self.kill_events = 0
        self.operator = OperatorState(self, self.on_operator)
        self._allocated = self._saturated = 0          # this diagnostics period
        self.saturated_steps = 0
        self.create_timer(0.02, self.check_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def allocator(self) -> ThrustAllocator:
        """The allocator in use (with the current health)."""
        return self.fta.allocator

    def on_health(self, msg) -> None:
        rep = self.decode("thruster health", health_from_msg, msg, self.m)
        if rep is None:
            return
        source, _t_ns, factors = rep
        if self.fta.report(source, factors):
            self.reconfigured(f"report of {source}")

    def reconfigured(self, why: str) -> None:
        self.reconfigurations.append((self.now_ns(), self.fta.health.tolist()))
        self.get_logger().warning(f"thruster health changed ({why}): {self.fta.board.describe()}"
                                  "; allocating with it from now on")

    def on_odometry(self, msg) -> None:
        if self.fta.detector is None:
            return
        odo = self.decode("odometry", odometry_from_cdr, msg, frames=self.frame_ids)
        if odo is None or not self.fresh("odometry", odo.t_ns, self.timeout_ns):
            return      # (a stamp from the future would hold the detector's clock ahead)
        new = self.fta.odometry(odo.t_ns / NS, odo.eta, odo.nu)
        if not new:
            return
        self.detections += [(odo.t_ns, j) for j in new]
        eff = self.fta.detector.effectiveness
        reasons = [""] * self.m
        for j in self.fta.detector.failed:
            reasons[j] = (f"failed: effectiveness estimated {eff[j]:.2f} < "
                          f"{self.p['detection_threshold']:g} (detected at "
                          f"{odo.t_ns / NS:.2f} s from commands vs motion)")
        self.publish(self.pub_health, health_msg(odo.t_ns, self.get_name(),
                                                 self.fta.detector.health(), reasons))
        self.reconfigured("failure detector: " + ", ".join(f"thruster {j}" for j in new))

    def on_operator(self) -> None:
        """The kill switch or the operation mode changed: stopped -> zero thrust now."""
        if self.operator.stop_reason:
            self.kill_events += 1
            self.publish_zeros()

    def publish_zeros(self) -> None:
        self.last_zero_ns = self.now_ns()
        if self.fta.detector is not None:
            self.fta.detector.command([0.0] * self.m)
        self.publish(self.pub, self.encode_forces(0, [0.0] * self.m))

    def on_wrench(self, msg) -> None:
        w = self.decode("wrench", wrench_from_cdr, msg, frames=self.frame_ids)
        if w is None or not self.fresh("wrench", w[0], self.timeout_ns):
            return
        t_ns, tau = w
        self.last_wrench_ns = self.now_ns()
        if self.holding:
            self.get_logger().info("wrenches are back: watchdog released")
            self.holding = False
        if self.operator.stop_reason:          # killed: zeros, whatever the wrench
            self.publish_zeros()
            self.answer(t_ns)
            return
        result = self.fta.allocate(tau)
        self.publish(self.pub, self.encode_forces(0, result.f.tolist()))
        self._allocated += 1
        if result.saturated:
            self._saturated += 1
            self.saturated_steps += 1
        self.command_times.add(t_ns, time.perf_counter_ns())
        self.answer(t_ns)

    def on_clock_jump_back(self, now_ns: int) -> None:
        if self.last_wrench_ns is not None:
            self.last_wrench_ns = now_ns      # the watchdog counts from the new time
        self.last_zero_ns = 0

    def _on_clock(self, _jump) -> None:
        # (called inside rcl's clock update, outside the node base's net under subscriptions:
        # the same net here)
        try:
            self.check_watchdog()
        except INPUT_ERRORS as exc:
            self.reject("clock", f"watchdog check failed: {type(exc).__name__}: {exc}")

    def check_watchdog(self) -> None:
        now = self.now_ns()
        if self.operator.stop_reason and (self.last_wrench_ns is None
                                          or now - self.last_wrench_ns > self.timeout_ns):
            if now - self.last_zero_ns >= self.period_ns:    # killed, no wrenches: zeros
                self.publish_zeros()
            return
        if self.last_wrench_ns is None:
            return                            # nothing was ever commanded: nothing to stop
        if now - self.last_wrench_ns <= self.timeout_ns:
            return
        if not self.holding:
            self.holding = True
            self.trips += 1
            self.get_logger().warning(f"no valid wrench for {(now - self.last_wrench_ns) / 1e9:.2f} s:"
                                      " commanding zero thrust")
        elif now - self.last_zero_ns < self.period_ns:
            return
        self.publish_zeros()

    #: A saturation share of the last period above this is worth a warning: the wrench the
    #: controller wants is mostly out of reach (a strong current, a derated thruster, gains).
    SATURATION_WARN = 0.5

    def check_allocation(self, stat: Status) -> None:
        """/diagnostics: the kill switch and operation mode, the watchdog, the saturation share
        of the period, failed thrusters; their values."""
        if self.operator.stop_reason:
            stat.merge_summary(DIAG_WARN, f"thrusters off: {self.operator.stop_reason} "
                                          "(zero forces)")
        elif self.holding:
            age = (self.now_ns() - (self.last_wrench_ns or 0)) / 1e9
            stat.merge_summary(DIAG_ERROR, f"watchdog holding: no valid wrench for {age:.1f} s, "
                                           "commanding zero thrust")
        if self._allocated and self._saturated / self._allocated > self.SATURATION_WARN:
            stat.merge_summary(DIAG_WARN, f"saturated in "
                                          f"{100 * self._saturated / self._allocated:.0f} "
                                          "% of the allocations of the last period")
        failed = [j for j, h in enumerate(self.fta.health) if h == 0.0]
        if failed:
            stat.merge_summary(DIAG_WARN, "allocating without failed thruster(s) "
                                          + ", ".join(map(str, failed)))
        share = self._saturated / self._allocated if self._allocated else 0.0
        stat.add("saturated share of the period", f"{share:.3f}")
        stat.add("allocations in the period", self._allocated)
        stat.add("watchdog holding", self.holding)
        stat.add("watchdog trips", self.trips)
        stat.add("kill switch", self.operator.killed)
        stat.add("operation mode", C.OPERATION_MODES[self.operator.mode])
        stat.add("thruster health", " ".join(f"{h:g}" for h in self.fta.health))
        self._allocated = self._saturated = 0

    def stats(self) -> dict:
        out = super().stats()
        out["watchdog_trips"] = self.trips
        out["kill_events"] = self.kill_events
        out["command_times"] = self.command_times.pairs()   # for the latency across the chain
        out["health_changes"] = self.reconfigurations
        out["detections"] = self.detections
        return out


def main(args=None) -> int:
    """Console script ``vortex-thrust-allocator``."""
    return run_node(ThrustAllocatorNode, "vortex-thrust-allocator", args)
