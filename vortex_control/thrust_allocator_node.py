"""rclpy node of the thrust allocator: body wrench -> 8 thruster forces with saturation (sec. 3.3)
and a zero-thrust watchdog, a thin shell around :mod:`vortex_control.allocation`."""
from __future__ import annotations

import time

from rclpy.clock import Clock, ClockType

from vortex_common.latency import StampRing
from vortex_msgs_py import contract as C
from vortex_msgs_py.cdr import forces_encoder, wrench_from_cdr
from vortex_msgs_py.node import PAIRING, PAIRING_EXACT, VortexNode, run_node
from vortex_msgs_py.parameters import Param

from .allocation import ThrustAllocator
from .vehicle import load_vehicle

#: Publication times the allocator keeps for the latency measurement (vortex-sil, bench): the
#: latest this many (22 minutes at 50 Hz, 1 MB), however long the node runs.
TIMES_KEPT = 65_536
ALLOCATOR_PARAMS = (
    Param("vehicle_file", "vehicle.yaml", "vehicle description (thruster matrix T and limits)"),
    Param("watchdog_timeout_s", 0.3, "zero thrust when no valid wrench came for this long "
          "(node clock) [s]", low=0.01, high=10.0),
    Param("watchdog_period_s", 0.1, "while the watchdog holds, zeros are republished this often "
          "[s]", low=0.01, high=10.0),
    PAIRING,
)


class ThrustAllocatorNode(VortexNode):
    """/control/wrench -> /thrusters/forces (exact saturated allocation), with a watchdog.

    The watchdog runs on the node clock: on every /clock message in simulation (so it acts
    within the timeout of sim time however fast the simulation runs) and on a 20 ms steady
    timer on the robot. When no valid wrench arrived for ``watchdog_timeout_s`` it publishes
    zero forces, then again every ``watchdog_period_s`` until wrenches come back. Wrenches with
    NaN/inf, another frame or a stamp further than the timeout from the node clock are
    rejected and do not feed the watchdog; a node clock that jumps back restarts its count.
    """

    PARAMS = ALLOCATOR_PARAMS

    def __init__(self, **kwargs) -> None:
        super().__init__("thrust_allocator", self.PARAMS, **kwargs)
        vehicle = load_vehicle(self.p["vehicle_file"])
        self.allocator = ThrustAllocator.from_params(vehicle.thrusters)
        self.m = vehicle.thrusters.count
        self.timeout_ns = int(self.p["watchdog_timeout_s"] * 1e9)
        self.period_ns = int(self.p["watchdog_period_s"] * 1e9)
        self.last_wrench_ns: int | None = None     # node-clock time of the last valid wrench
        self.holding = False
        self.last_zero_ns = 0
        self.trips = 0
        self.command_times = StampRing(TIMES_KEPT)   # (wrench stamp, CLOCK_MONOTONIC ns)
        self.pub = self.publisher(C.FORCES)
        self.encode_forces = forces_encoder(self.m).encode
        self.subscribe(C.WRENCH, self.on_wrench, raw=True,
                       latest=self.p["pairing"] != PAIRING_EXACT)
        self.subscribe(C.CLOCK, lambda _msg: self.check_watchdog())
        self.create_timer(0.02, self.check_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def on_wrench(self, msg) -> None:
        w = self.decode("wrench", wrench_from_cdr, msg)
        if w is None or not self.fresh("wrench", w[0], self.timeout_ns):
            return
        t_ns, tau = w
        self.last_wrench_ns = self.now_ns()
        if self.holding:
            self.get_logger().info("wrenches are back: watchdog released")
            self.holding = False
        self.publish(self.pub, self.encode_forces(0, self.allocator.allocate(tau).f.tolist()))
        self.command_times.add(t_ns, time.perf_counter_ns())
        self.answer(t_ns)

    def on_clock_jump_back(self, now_ns: int) -> None:
        if self.last_wrench_ns is not None:
            self.last_wrench_ns = now_ns      # the watchdog counts from the new time
        self.last_zero_ns = 0

    def check_watchdog(self) -> None:
        if self.last_wrench_ns is None:
            return                            # nothing was ever commanded: nothing to stop
        now = self.now_ns()
        if now - self.last_wrench_ns <= self.timeout_ns:
            return
        if not self.holding:
            self.holding = True
            self.trips += 1
            self.get_logger().warning(f"no valid wrench for {(now - self.last_wrench_ns) / 1e9:.2f} s:"
                                      " commanding zero thrust")
        elif now - self.last_zero_ns < self.period_ns:
            return
        self.last_zero_ns = now
        self.publish(self.pub, self.encode_forces(0, [0.0] * self.m))

    def stats(self) -> dict:
        out = super().stats()
        out["watchdog_trips"] = self.trips
        out["command_times"] = self.command_times.pairs()   # for the latency across the chain
        return out


def main(args=None) -> int:
    """Console script ``vortex-thrust-allocator``."""
    return run_node(ThrustAllocatorNode, "vortex-thrust-allocator", args)
