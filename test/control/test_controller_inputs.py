"""The controller takes the standard inputs (issue 19, item 5): /odometry from whatever estimator
the vehicle has and a /guidance/reference of the guidance's entries alone, so a plain rclpy
publisher of each (no guidance node, none of this package's codecs) drives it; its wrench is the
control cycle's (the core, stepped here on the same inputs), on the robot's pairing."""
from __future__ import annotations

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState

from rosutil import released
from vortex_control.allocation import AllocationSettings, ThrustAllocator
from vortex_control.backstepping import BacksteppingGains, PathReference
from vortex_control.controller_node import ControllerNode
from vortex_control.cycle import ControlCycle
from vortex_control.depth import LevelParams
from vortex_control.thruster_health import FaultTolerantAllocator
from vortex_control.vehicle import load_vehicle
from vortex_msgs_py import contract as C
from vortex_msgs_py import convert as V

NS = 1_000_000_000
STEP = 20_000_000
#: The reference entries, as another team's guidance would name them (the contract's names).
NAMES = ["x_d", "y_d", "psi_d", "x_d_s", "y_d_s", "psi_d_s", "x_d_s2", "y_d_s2", "psi_d_s2",
         "v_s", "v_s_s", "v_s_t", "s_dot", "z_d", "s", "u_d", "omega"]


def stamp(msg, t_ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, NS)


class PlainGuidance(Node):
    """An estimator and a guidance of someone else's: rclpy publishers with depth 10, messages
    filled by hand; keeps the wrenches."""

    def __init__(self, context) -> None:
        super().__init__("plain", context=context)
        self.clock = self.create_publisher(Clock, "/clock", 10)
        self.odom = self.create_publisher(Odometry, "/odometry", 10)
        self.ref = self.create_publisher(JointState, "/guidance/reference", 10)
        self.wrenches: list = []
        self.create_subscription(C.WRENCH.msg_type, C.WRENCH.name, self.wrenches.append,
                                 C.reader_qos(C.WRENCH))

    def odometry(self, t_ns: int, eta: np.ndarray, nu: np.ndarray) -> None:
        m = Odometry()
        stamp(m, t_ns)
        m.header.frame_id, m.child_frame_id = "odom", "base_link"
        p = m.pose.pose
        p.position.x, p.position.y, p.position.z = (float(v) for v in eta[:3])
        # R = R_z(psi) R_y(theta) R_x(phi) (Fossen 2.18): intrinsic z-y-x
        x, y, z, w = Rotation.from_euler("ZYX", [eta[5], eta[4], eta[3]]).as_quat()
        p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = x, y, z, w
        tw = m.twist.twist
        tw.linear.x, tw.linear.y, tw.linear.z = (float(v) for v in nu[:3])
        tw.angular.x, tw.angular.y, tw.angular.z = (float(v) for v in nu[3:])
        self.odom.publish(m)

    def reference(self, t_ns: int, values: np.ndarray) -> None:
        m = JointState()
        stamp(m, t_ns)
        m.header.frame_id = "odom"
        m.name = list(NAMES)
        m.position = [float(v) for v in values]
        self.ref.publish(m)


def oracle(p: dict) -> ControlCycle:
    """The control cycle the controller's parameters describe, built here from the cores."""
    veh = load_vehicle(p["vehicle_file"])
    settings = AllocationSettings.from_values(p["dof_weights"], p["thruster_weights"],
                                              p["priority"])
    alloc = FaultTolerantAllocator(ThrustAllocator.from_settings(veh.thrusters, settings))
    return ControlCycle.for_vehicle(
        veh.M3, veh.D3, veh.M[2, 2], veh.D[2, 2],
        BacksteppingGains.from_values(K1=p["K1"], K2=p["K2"], kappa=p["kappa"], Ki=p["Ki"],
                                      xi_max=p["xi_max"]),
        p["depth_omega_ref"], p["depth_zeta_ref"], p["depth_Kp"], p["depth_Ki"], p["depth_Kd"],
        LevelParams(Kp_roll=p["roll_Kp"], Kd_roll=p["roll_Kd"], Kp_pitch=p["pitch_Kp"],
                    Kd_pitch=p["pitch_Kd"]),
        p["lag_compensation_s"], p["lag_filter_s"], p["control_period_s"], allocator=alloc)


def test_a_plain_odometry_and_reference_publisher_drive_the_controller(ros):
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter("use_sim_time", value=True), *released(),
        Parameter("Ki", value=[0.5, 0.5, 0.2])]))             # the integral state in play too
    assert ctl.p["pairing"] == "newest"                        # the robot's
    plain = ros.add(PlainGuidance(ros.context))
    assert ros.spin_until(lambda: plain.odom.get_subscription_count() >= 1
                          and plain.ref.get_subscription_count() >= 1
                          and plain.clock.get_subscription_count() >= 1, 10.0)
    rng = np.random.default_rng(19)
    cycle, prev = oracle(ctl.p), None
    for k in range(8):
        t = NS + k * STEP
        eta = np.array([0.2, -0.1, 1.2, 0.02, -0.03, 0.3]) + 0.05 * rng.normal(size=6)
        nu = np.array([0.3, 0.02, -0.01, 0.0, 0.01, 0.05]) + 0.02 * rng.normal(size=6)
        ref = np.zeros(len(NAMES))
        ref[0:3] = (0.5 + 0.01 * k, 0.0, 0.25)                 # eta_d
        ref[3:6] = (1.0, 0.1, 0.05)                            # eta_d^s
        ref[9], ref[12], ref[13] = 0.4, 0.4, 1.0               # v_s, s_dot, z_d
        plain.clock.publish(Clock(clock=V.time_msg(t)))
        assert ros.spin_until(lambda: ctl.get_clock().now().nanoseconds >= t, 5.0)
        plain.odometry(t, eta, nu)
        assert ros.spin_until(lambda: ctl.received[C.ODOMETRY.name] == k + 1, 5.0)
        plain.reference(t, ref)
        assert ros.spin_until(lambda: len(plain.wrenches) == k + 1, 5.0), dict(ctl.rejected)
        # the core on the same inputs: xi integrated over the step, then the cycle
        if prev is not None:
            cycle.integrate(prev, STEP / 1e9)
        prev = cycle.step(eta, nu, PathReference(
            eta_d=ref[0:3], eta_d_s=ref[3:6], eta_d_s2=ref[6:9], v_s=ref[9], v_s_s=ref[10],
            v_s_t=ref[11], s_dot=ref[12]), ref[13])
        t_w, tau = V.wrench_from_msg(plain.wrenches[-1])
        assert t_w == t
        np.testing.assert_allclose(tau, prev.tau, rtol=1e-9, atol=1e-9)
    assert np.abs(prev.tau).max() > 1.0 and ctl.rejected.total() == 0
