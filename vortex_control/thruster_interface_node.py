"""rclpy node of the thruster interface: thruster forces -> ESC pulse widths from the T200 curve at
the supply voltage, neutral on kill switch, watchdog or shutdown; a thin shell around
:mod:`vortex_control.thruster_interface`."""
from __future__ import annotations

import time

from rclpy.clock import Clock, ClockType
from std_msgs.msg import MultiArrayDimension, UInt16MultiArray

from vortex_msgs_py import contract as C
from vortex_msgs_py.cdr import forces_from_cdr
from vortex_msgs_py.diagnostics import Status
from vortex_msgs_py.node import VortexNode
from vortex_msgs_py.operator import OPERATOR_PARAMS
from vortex_msgs_py.parameters import Param
from vortex_msgs_py.runtime import run_node

from .thruster_interface import PwmMap, ThrustCurve, load_interface, load_thrust_table
from .vehicle import load_vehicle

#: After publishing the neutral pulses at shutdown, give DDS this long to deliver them [s].
SHUTDOWN_FLUSH_S = 0.2

INTERFACE_PARAMS = (
    Param("vehicle_file", "vehicle.yaml", "vehicle description: thruster count, and each ESC's "
          "direction, trim, dead band, pulse limits and channel (thrusters.interface)"),
    Param("supply_voltage_V", 12.0, "the thrusters' supply voltage [V]; the T200 curve is "
          "interpolated to it, and the force limits follow", low=10.0, high=20.0),
    Param("watchdog_timeout_s", 0.5, "neutral pulses when no valid forces came for this long "
          "[s]", low=0.01, high=10.0),
    Param("neutral_period_s", 0.1, "while neutral (kill switch, watchdog), the pulses are "
          "republished this often [s]", low=0.01, high=10.0),
    OPERATOR_PARAMS[0],          # start_killed: the robot's safe start, as the other nodes
)


def pwm_msg(pulses: list[int]) -> UInt16MultiArray:
    """std_msgs/UInt16MultiArray of the pulses [us] in ESC channel order."""
    m = UInt16MultiArray()
    m.layout.dim = [MultiArrayDimension(label="esc", size=len(pulses), stride=len(pulses))]
    m.data = list(pulses)
    return m


class ThrusterInterfaceNode(VortexNode):
    """/thrusters/forces -> /thrusters/pwm (microseconds, ESC channel order).

    Neutral (1500 us on every channel): at start until the first forces, while
    /control/kill_switch is true, when no valid forces came for ``watchdog_timeout_s`` (steady
    clock: this node drives hardware), and once more at shutdown. While neutral the pulses are
    republished every ``neutral_period_s``, so an ESC board that missed one still stops.
    Forces with another count or NaN/inf are rejected (and do not feed the watchdog).
    """

    PARAMS = INTERFACE_PARAMS

    def __init__(self, **kwargs) -> None:
        super().__init__("thruster_interface", self.PARAMS, **kwargs)
        self.updater.add("kill switch and watchdog", self.check_output)
        p = self.p
        m = load_vehicle(p["vehicle_file"]).thrusters.count
        self.m = m
        params = load_interface(p["vehicle_file"], m)
        curve = ThrustCurve(load_thrust_table(params.thrust_curve), p["supply_voltage_V"],
                            params.deadband_us)
        self.map = PwmMap(curve, params)
        self.killed = p["start_killed"]
        self.holding = True                    # neutral until the first forces
        self.last_forces = None                # steady time of the last valid forces [s]
        self.last_neutral = 0.0
        self.kills = self.trips = 0
        self.pub = self.publisher(C.PWM)
        # best effort: hears the allocator and a best-effort publisher alike (vortex-auv's
        # thruster_forces are sensor-data QoS)
        self.subscribe(C.FORCES, self.on_forces, raw=True, sensor=True)
        self.subscribe(C.KILL_SWITCH, self.on_kill_switch)
        # and from a volatile publisher too (operator.py: ros2 topic pub, vortex-auv's manager)
        self.subscribe(C.KILL_SWITCH, self.on_kill_switch, qos=C.QOS_STATE_VOLATILE,
                       entity_id="volatile")
        self.create_timer(0.02, self.check, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"T200 at {curve.voltage:g} V ({curve.source}): {curve.f_min:.2f} .. "
            f"{curve.f_max:.2f} N per thruster; dead band +-{params.deadband_us:g} us")
        vehicle = load_vehicle(p["vehicle_file"]).thrusters
        over = [j for j in range(m) if vehicle.f_max[j] > self.map.f_max[j] + 1e-9
                or vehicle.f_min[j] < self.map.f_min[j] - 1e-9]
        if over:
            self.get_logger().warning(
                f"the allocator's force limits [{vehicle.f_min.min():g}, {vehicle.f_max.max():g}] "
                f"N exceed what thrusters {over} reach at {curve.voltage:g} V: commands beyond "
                f"are held at the curve's end (counted as saturated)")
        self.send_neutral(time.monotonic())

    def on_kill_switch(self, msg) -> None:
        killed = bool(msg.data)
        if killed and not self.killed:
            self.kills += 1
            self.get_logger().warning("kill switch: thrusters off (neutral)")
            self.send_neutral(time.monotonic())
        elif not killed and self.killed:
            self.get_logger().info("kill switch released: thrusters follow the forces again")
        self.killed = killed

    def on_forces(self, msg) -> None:
        f = self.decode("thruster forces", forces_from_cdr, msg, self.m)
        if f is None:
            return
        self.last_forces = time.monotonic()
        if self.killed:
            return
        if self.holding:
            self.holding = False
            self.get_logger().info("forces coming: thrusters running")
        self.publish(self.pub, pwm_msg(self.map.pulses(f.tolist())))

    def check(self) -> None:
        now = time.monotonic()
        if not self.holding and not self.killed and (
                self.last_forces is None or now - self.last_forces > self.p["watchdog_timeout_s"]):
            self.holding = True
            self.trips += 1
            self.get_logger().warning(f"no valid forces for {self.p['watchdog_timeout_s']:g} s: "
                                      "neutral")
        if (self.holding or self.killed) and now - self.last_neutral >= self.p["neutral_period_s"]:
            self.send_neutral(now)

    def send_neutral(self, now: float) -> None:
        self.last_neutral = now
        self.publish(self.pub, pwm_msg(self.map.neutral()))

    def on_shutdown(self, executor) -> None:
        """Neutral on the way out (SIGINT/SIGTERM, end of the launch)."""
        self.send_neutral(time.monotonic())
        end = time.monotonic() + SHUTDOWN_FLUSH_S
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)

    def check_output(self, stat: Status) -> None:
        """/diagnostics: the kill switch, the watchdog."""
        from vortex_msgs_py.convert import DIAG_ERROR, DIAG_WARN
        if self.killed:
            stat.merge_summary(DIAG_WARN, "thrusters off: kill switch (neutral pulses)")
        elif self.holding and self.received[C.FORCES.name]:
            stat.merge_summary(DIAG_ERROR, "watchdog holding: no valid forces, neutral pulses")

    def stats(self) -> dict:
        out = super().stats()
        out.update(saturated=self.map.saturated, kill_switch_events=self.kills,
                   watchdog_trips=self.trips)
        return out


def main(args=None) -> int:
    """Console script ``vortex-thruster-interface``."""
    return run_node(ThrusterInterfaceNode, "vortex-thruster-interface", args)
