"""Depth reference model and PID (sec. 3.5.4) against scipy's LTI tools and the heave CDM (3.4)."""
import math

import numpy as np
import pytest
from scipy import signal

from vortex_control.depth import (DepthController, DepthControlError, DepthParams,
                                  DepthReferenceModel, LevelParams, level_hold)


def test_reference_model_equals_continuous_third_order_filter():
    w, zeta, dt = 0.6, 1.0, 0.02
    ref = DepthReferenceModel(w, zeta, dt, z0=0.0)
    zd = np.array([ref.step(2.0) for _ in range(1500)])
    # oracle: step response of w^3 / ((s + w)(s^2 + 2 zeta w s + w^2)) (Fossen 12.13)
    sys = signal.lti([w ** 3], np.polymul([1, w], [1, 2 * zeta * w, w ** 2]))
    t = dt * np.arange(0, 1501)
    _, y = signal.step(sys, T=t)
    np.testing.assert_allclose(zd[:, 0], 2.0 * y[1:], atol=1e-6)
    np.testing.assert_allclose(zd[:, 1], np.gradient(zd[:, 0], dt), atol=2e-3)
    assert zd[-1, 0] == pytest.approx(2.0, abs=1e-4)
    assert np.all(zd[:, 0] <= 2.0 + 1e-9)   # critically damped: no overshoot


def simulate_heave(params, M33, D33, b3, r, z0=0.0, t_end=60.0, dt=0.02):
    ctl = DepthController(params, dt, z0=z0)
    z, w = z0, 0.0
    zs, zds = [], []
    for _ in range(int(t_end / dt)):
        tau, zd = ctl.step(r, z, w)
        # exact integration of M33 w_dot + D33 w = tau + b3 over one dt (ZOH)
        a = D33 / M33
        w_inf = (tau + b3) / D33
        w_new = w_inf + (w - w_inf) * math.exp(-a * dt)
        z += w_inf * dt + (w - w_inf) * (1 - math.exp(-a * dt)) / a
        w = w_new
        zs.append(z)
        zds.append(zd[0])
    return np.array(zs), np.array(zds)


def test_pid_tracks_reference_and_rejects_bias(vehicle):
    M33, D33 = vehicle.M[2, 2], vehicle.D[2, 2]
    p = DepthParams(omega_ref=0.6, zeta_ref=1.0, Kp=60, Ki=6, Kd=50, M33=M33, D33=D33)
    z, zd = simulate_heave(p, M33, D33, b3=0.0, r=1.5)
    # feedforward inverts the CDM: what is left is the zero-order hold of a 0.02 s period
    assert np.abs(z - zd).max() < 1e-2
    z, zd = simulate_heave(p, M33, D33, b3=-5.0, r=1.5)  # 5 N positive buoyancy
    assert abs(z[-1] - 1.5) < 1e-3           # integral action removes the offset
    no_i = DepthParams(omega_ref=0.6, zeta_ref=1.0, Kp=60, Ki=0, Kd=50, M33=M33, D33=D33)
    z2, _ = simulate_heave(no_i, M33, D33, b3=-5.0, r=1.5)
    assert z2[-1] == pytest.approx(1.5 - 5.0 / 60.0, abs=2e-3)   # P-only offset b/Kp


def test_bad_parameters_and_input():
    with pytest.raises(DepthControlError, match="omega_ref"):
        DepthParams(omega_ref=0.0, zeta_ref=1, Kp=1, Ki=1, Kd=1, M33=1, D33=1)
    with pytest.raises(DepthControlError, match="Kd"):
        DepthParams(omega_ref=1, zeta_ref=1, Kp=1, Ki=1, Kd=-1, M33=1, D33=1)
    ctl = DepthController(DepthParams(1, 1, 1, 1, 1, 1, 1), 0.02)
    with pytest.raises(DepthControlError):
        ctl.step(float("nan"), 0.0, 0.0)
    with pytest.raises(DepthControlError):
        ctl.step(1.0, float("inf"), 0.0)


def test_level_hold_opposes_roll_and_pitch():
    g = LevelParams(10.0, 4.0, 8.0, 3.0)
    assert level_hold(0.1, -0.2, 0.5, 0.0, g) == pytest.approx((-1.0 - 2.0, 1.6))
    with pytest.raises(DepthControlError):
        LevelParams(-1.0, 0, 0, 0)
