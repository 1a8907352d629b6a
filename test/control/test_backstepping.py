"""Backstepping maneuvering controller (sec. 6.4) against its Lyapunov analysis.

The plant is the control design model (3.3) itself (nominal model, no thruster lag or
saturation), integrated in continuous time with the control law evaluated inside the ODE, so
that the Lyapunov argument applies exactly. The reference is an analytic circle with a varying
speed assignment, independent of the path-generation module.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vortex_common.angles import wrap_to_pi
from vortex_common.model import rotation_z
from vortex_control.backstepping import (BacksteppingController, BacksteppingGains, ControllerError,
                                         PathReference, control_law, lyapunov_V2)

R0 = 4.0          # circle radius [m]
U0, U1 = 0.4, 0.15  # u_d(s) = U0 + U1 sin(s) [m/s]


def reference(s, eta, mu):
    eta_d = np.array([R0 * math.sin(s), R0 * (1 - math.cos(s)), s])
    eta_d_s = np.array([R0 * math.cos(s), R0 * math.sin(s), 1.0])
    eta_d_s2 = np.array([-R0 * math.sin(s), R0 * math.cos(s), 0.0])
    norm_p = R0  # |p_d^s|
    v_s = (U0 + U1 * math.sin(s)) / norm_p
    v_s_s = U1 * math.cos(s) / norm_p
    e = eta - eta_d
    e[2] = wrap_to_pi(e[2])
    omega = mu * eta_d_s @ e / np.linalg.norm(eta_d_s)   # (6.5)
    return PathReference(eta_d, eta_d_s, eta_d_s2, v_s, v_s_s, 0.0, v_s + omega), omega


def closed_loop(M, D, gains, mu, b, x0, t_end=40.0):
    Minv = np.linalg.inv(M)

    def f(t, x):
        eta, nu, xi, s = x[:3], x[3:6], x[6:9], x[9]
        ref, _ = reference(s, eta, mu)
        out = control_law(eta, nu, xi, ref, M, D, gains)
        eta_dot = rotation_z(eta[2]) @ nu                       # (3.3a)
        nu_dot = Minv @ (out.tau + b - D @ nu)                  # (3.3b)
        return np.concatenate((eta_dot, nu_dot, out.xi_dot, [ref.s_dot]))

    t = np.linspace(0.0, t_end, 4001)
    sol = solve_ivp(f, (0.0, t_end), x0, t_eval=t, rtol=1e-10, atol=1e-12, method="DOP853")
    assert sol.success
    return sol


def lyapunov_along(sol, M, D, gains, mu, b):
    V, bound, exact = [], [], []
    K1t, K2t = gains.K1_tilde, gains.K2_tilde
    for x in sol.y.T:
        eta, nu, xi, s = x[:3], x[3:6], x[6:9], x[9]
        ref, omega = reference(s, eta, mu)
        out = control_law(eta, nu, xi, ref, M, D, gains)
        Ki = gains.Ki
        xi_t = xi - (np.linalg.solve(Ki, b) if np.any(Ki) else 0.0)
        z1, z2 = out.z1, out.z2
        V.append(lyapunov_V2(z1, z2, xi_t, M, Ki))
        # sec. 6.4: V2_dot <= -z1' K1 z1 - z2' K2 z2 (after Young's inequality); exactly
        # V2_dot = -z1' K1~ z1 + z1' z2 - z2' (D + K2~) z2 - z1' R^T eta_d^s omega
        bound.append(-z1 @ gains.K1 @ z1 - z2 @ gains.K2 @ z2)
        exact.append(-z1 @ K1t @ z1 + z1 @ z2 - z2 @ (D + K2t) @ z2
                     - z1 @ rotation_z(eta[2]).T @ ref.eta_d_s * omega)
    return np.array(V), np.array(bound), np.array(exact)


@pytest.fixture()
def design(vehicle):
    return vehicle.M3, vehicle.D3


@pytest.mark.parametrize("mu, Ki, b", [
    (0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),      # tracking update law, PD
    (0.02, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),     # unit-tangent gradient law (6.5)
    (0.05, (2.0, 2.0, 0.5), (3.0, -2.0, 0.4)),    # integral action against a constant bias
])
def test_lyapunov_V2_decreases_from_offset_start(design, mu, Ki, b):
    M, D = design
    gains = BacksteppingGains.from_values(K1=[0.5, 0.5, 1.0], K2=[20, 20, 4], kappa=0.5, Ki=Ki)
    b = np.array(b, dtype=float)
    x0 = np.array([1.0, -1.5, 0.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # 1.8 m, 34 deg off
    sol = closed_loop(M, D, gains, mu, b, x0)
    V, bound, exact = lyapunov_along(sol, M, D, gains, mu, b)
    t = sol.t
    dV = np.gradient(V, t)
    # independent check of the analysis: numerical dV/dt equals the exact expression ...
    np.testing.assert_allclose(dV[2:-2], exact[2:-2], atol=2e-3 * np.abs(exact).max())
    # ... and respects the bound of sec. 6.4, hence V2 decreases monotonically
    assert np.all(dV[2:-2] <= bound[2:-2] + 2e-3 * np.abs(bound).max())
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert V[-1] < 1e-3 * V[0]
    # and the geometric task is met: pose converges to eta_d(s)
    ref, _ = reference(sol.y[9, -1], sol.y[:3, -1], mu)
    e = sol.y[:3, -1] - ref.eta_d
    assert np.linalg.norm(e) < 1e-2


def test_dynamic_task_path_speed_converges(design):
    M, D = design
    gains = BacksteppingGains.from_values(K1=[0.5, 0.5, 1.0], K2=[20, 20, 4], kappa=0.5)
    x0 = np.array([0.5, -0.5, 0.2, 0, 0, 0, 0, 0, 0, 0.0])
    sol = closed_loop(M, D, gains, 0.05, np.zeros(3), x0)
    # (3.7): s_dot - v_s(s) -> 0; with the gradient law s_dot - v_s = omega -> 0
    _, omega = reference(sol.y[9, -1], sol.y[:3, -1], 0.05)
    assert abs(omega) < 1e-4
    # speed along the path equals u_d(s)
    u = np.hypot(sol.y[3, -1], sol.y[4, -1])
    assert u == pytest.approx(U0 + U1 * math.sin(sol.y[9, -1]), rel=1e-3)


def test_feedforward_is_exact_on_the_path(design):
    # On the path with nu = alpha1 the law must be the inverse dynamics: tau = D nu + M nu_dot
    M, D = design
    gains = BacksteppingGains.from_values(K1=[0.5, 0.5, 1.0], K2=[20, 20, 4], kappa=0.5)
    s = 0.7
    ref, _ = reference(s, np.zeros(3), 0.0)
    eta = ref.eta_d.copy()
    v_s = ref.v_s
    nu = rotation_z(eta[2]).T @ ref.eta_d_s * v_s            # the body velocity along the path
    out = control_law(eta, nu, np.zeros(3), ref, M, D, gains)
    np.testing.assert_allclose(out.z1, 0.0, atol=1e-12)
    np.testing.assert_allclose(out.z2, 0.0, atol=1e-12)
    h = 1e-6   # nu along the path as a function of s, differentiated numerically
    def nu_of(s_):
        r_, _ = reference(s_, np.zeros(3), 0.0)
        return rotation_z(r_.eta_d[2]).T @ r_.eta_d_s * r_.v_s
    nu_dot = (nu_of(s + h) - nu_of(s - h)) / (2 * h) * v_s
    np.testing.assert_allclose(out.tau, D @ nu + M @ nu_dot, rtol=1e-6, atol=1e-8)


def test_heading_error_wrapped(design):
    M, D = design
    gains = BacksteppingGains.from_values(K1=[0.5, 0.5, 1.0], K2=[20, 20, 4], kappa=0.5)
    ref = PathReference(np.array([0, 0, math.pi - 0.05]), np.array([1.0, 0, 0]), np.zeros(3),
                        0.0, 0.0, 0.0, 0.0)
    out = control_law(np.array([0, 0, -math.pi + 0.05]), np.zeros(3), np.zeros(3), ref, M, D, gains)
    assert out.z1[2] == pytest.approx(0.1)


def test_integral_state_and_anti_windup(design):
    M, D = design
    gains = BacksteppingGains.from_values(K1=[0.5, 0.5, 1.0], K2=[20, 20, 4], kappa=0.5,
                                          Ki=[1, 1, 1], xi_max=[0.1, 0.2, 0.3])
    ctl = BacksteppingController(M, D, gains)
    ref = PathReference(np.zeros(3), np.array([1.0, 0, 0]), np.zeros(3), 0.0, 0.0, 0.0, 0.0)
    for _ in range(100):
        out = ctl.compute(np.array([5.0, -5.0, 1.0]), np.zeros(3), ref)
        ctl.integrate(out, 0.1)
    np.testing.assert_allclose(np.abs(ctl.xi), [0.1, 0.2, 0.3])
    ctl.reset()
    np.testing.assert_array_equal(ctl.xi, 0.0)


@pytest.mark.parametrize("kwargs, field", [
    (dict(K1=[0, 1, 1], K2=[1, 1, 1], kappa=1.0), "K1"),
    (dict(K1=[1, 1, 1], K2=[1, 1], kappa=1.0), "K2"),
    (dict(K1=[1, 1, 1], K2=[1, 1, 1], kappa=0.0), "kappa"),
    (dict(K1=[1, 1, 1], K2=[1, 1, 1], kappa=1.0, Ki=[-1, 0, 0]), "Ki"),
    (dict(K1=[1, 1, np.nan], K2=[1, 1, 1], kappa=1.0), "K1"),
])
def test_bad_gains_named(kwargs, field):
    with pytest.raises(ControllerError, match=field):
        BacksteppingGains.from_values(**kwargs)


def test_non_finite_state_rejected(design):
    M, D = design
    ctl = BacksteppingController(M, D, BacksteppingGains.from_values([1, 1, 1], [1, 1, 1], 1.0))
    ref = PathReference(np.zeros(3), np.array([1.0, 0, 0]), np.zeros(3), 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ControllerError, match="non-finite"):
        ctl.compute(np.array([np.nan, 0, 0]), np.zeros(3), ref)
