"""vortex_common.model and vortex_sim.model against closed forms, physical laws and independent constructions."""
import math

import numpy as np
import pytest
from scipy.linalg import eig

from vortex_common.model import J, angular_transform, kinematics, restoring, rotation_matrix
from vortex_sim.model import PlantParams, VehicleModel, dynamics, rk4_step


def elementary(axis, a):
    c, s = math.cos(a), math.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


@pytest.mark.parametrize("seed", range(5))
def test_rotation_is_zyx_composition(seed):
    phi, theta, psi = np.random.default_rng(seed).uniform(-1.2, 1.2, 3)
    R = rotation_matrix(phi, theta, psi)
    np.testing.assert_allclose(R, elementary("z", psi) @ elementary("y", theta) @ elementary("x", phi),
                               atol=1e-14)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)


@pytest.mark.parametrize("seed", range(5))
def test_euler_rates_reproduce_body_rates(seed):
    # Oracle: R_dot = R S(omega) for body rates omega; integrate the Euler angles with T_Theta
    rng = np.random.default_rng(seed)
    Theta = rng.uniform(-0.8, 0.8, 3)
    omega = rng.normal(size=3)
    h = 1e-6
    Theta_dot = angular_transform(Theta[0], Theta[1]) @ omega
    R_dot = (rotation_matrix(*(Theta + h * Theta_dot)) - rotation_matrix(*(Theta - h * Theta_dot))) / (2 * h)
    np.testing.assert_allclose(R_dot, rotation_matrix(*Theta) @ skew(omega), atol=1e-8)
    Jm = J(np.r_[0, 0, 0, Theta])
    np.testing.assert_allclose(Jm[:3, :3], rotation_matrix(*Theta))
    np.testing.assert_array_equal(Jm[:3, 3:], 0.0)
    nu = rng.normal(size=6)
    np.testing.assert_allclose(kinematics(np.r_[1, 2, 3, Theta], nu), Jm @ nu, atol=1e-14)


def test_dynamics_is_eq_4_9(vehicle):
    # nu_dot = M^-1 (T f + b - D nu - g(eta)) written the long way
    b0, b1, period, t = np.array([1, -2, 3, 0.1, -0.2, 0.3]), np.array([0, 4, 0, 0, 0, 0.5]), 60.0, 7.0
    plant = PlantParams.from_vehicle(vehicle, alpha=0.3, bias=b0, bias_slow=b1, bias_period=period)
    rng = np.random.default_rng(7)
    x = np.concatenate((rng.normal(size=6) * 0.3, rng.normal(size=6), rng.normal(size=8) * 10))
    u = rng.normal(size=8) * 50
    xd = dynamics(t, x, u, plant)
    M, D = 1.3 * vehicle.M, 1.3 * vehicle.D
    g = restoring(x[:6], vehicle.W, vehicle.B, vehicle.r_g, vehicle.r_b)
    b = b0 + b1 * math.sin(2 * math.pi * t / period)        # the slow bias at time t
    nu_dot = np.linalg.solve(M, vehicle.thrusters.T @ x[12:] + b - D @ x[6:12] - g)
    np.testing.assert_allclose(xd[6:12], nu_dot, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(xd[:6], J(x[:6]) @ x[6:12], atol=1e-12)
    np.testing.assert_allclose(xd[12:], (np.clip(u, -29.4, 34.8) - x[12:]) / 0.4)


def test_restoring_matches_thesis_linearisation(vehicle):
    # sec. 4.6: g(eta) = G eta, G = diag(0, 0, 0, aW, aW, 0) for small angles and W = B
    a, W = vehicle.metacentric_height, vehicle.W
    eta = np.array([1.0, 2.0, 3.0, 0.01, -0.02, 0.5])
    g = restoring(eta, vehicle.W, vehicle.B, vehicle.r_g, vehicle.r_b)
    np.testing.assert_allclose(g, [0, 0, 0, a * W * 0.01, -a * W * 0.02, 0], rtol=1e-3, atol=1e-12)


def test_free_decay_translation_closed_form(vehicle):
    # tau = 0, level: u(t) = u0 exp(-t D11/M11) and x(t) = u0 M11/D11 (1 - exp(-t D11/M11))
    plant = PlantParams.from_vehicle(vehicle)
    nu0 = [0.3, -0.2, 0.1, 0.0, 0.0, 0.0]
    sim = VehicleModel(plant, nu0=nu0)
    dt, n = 0.02, 500
    for _ in range(n):
        sim.step(np.zeros(8), dt)
    t = n * dt
    rate = np.diag(vehicle.D)[:3] / np.diag(vehicle.M)[:3]
    np.testing.assert_allclose(sim.nu[:3], np.array(nu0[:3]) * np.exp(-rate * t), rtol=1e-7)
    np.testing.assert_allclose(sim.eta[:3], np.array(nu0[:3]) / rate * (1 - np.exp(-rate * t)), rtol=1e-7)
    np.testing.assert_allclose(sim.nu[3:], 0.0, atol=1e-12)


def energy(x, vehicle):
    # kinetic 1/2 nu' M nu + restoring potential a W (1 - cos(phi) cos(theta)) (r_g = 0, W = B)
    nu = x[6:12]
    a, W = vehicle.metacentric_height, vehicle.W
    return 0.5 * nu @ vehicle.M @ nu + a * W * (1.0 - math.cos(x[3]) * math.cos(x[4]))


def test_energy_dissipated_at_rate_of_damping(vehicle):
    # Physical law: with tau = 0 and no Coriolis, dE/dt = -nu' D nu <= 0
    plant = PlantParams.from_vehicle(vehicle)
    sim = VehicleModel(plant, eta0=[0, 0, 1, 0.2, -0.15, 0.3], nu0=[0.4, 0.2, -0.1, 0.3, -0.2, 0.5])
    dt = 0.005
    E = [energy(sim.x, vehicle)]
    P = [float(sim.nu @ vehicle.D @ sim.nu)]
    for _ in range(2000):
        sim.step(np.zeros(8), dt)
        E.append(energy(sim.x, vehicle))
        P.append(float(sim.nu @ vehicle.D @ sim.nu))
    E, P = np.array(E), np.array(P)
    assert np.all(np.diff(E) < 1e-12)
    dE = (E[2:] - E[:-2]) / (2 * dt)
    np.testing.assert_allclose(dE, -P[1:-1], atol=1e-4 * P.max())
    assert E[-1] < 0.01 * E[0]


def test_steady_surge_speed_is_X_over_D11(vehicle):
    T = vehicle.thrusters.T
    X = 12.0
    f = np.linalg.pinv(T) @ np.array([X, 0, 0, 0, 0, 0])
    for alpha in (0.0, 0.5):
        plant = PlantParams.from_vehicle(vehicle, alpha=alpha)
        sim = VehicleModel(plant)
        for _ in range(3000):
            sim.step(f, 0.02)
        np.testing.assert_allclose(sim.nu[0], X / ((1 + alpha) * vehicle.D[0, 0]), rtol=1e-6)
        np.testing.assert_allclose(sim.nu[1:], 0.0, atol=1e-9)


def test_roll_pitch_restoring_oscillation_matches_linear_eigenvalues(vehicle):
    # Independent oracle: eigenvalues of the linearised rotational dynamics
    #   M_rot q_ddot + D_rot q_dot + G q = 0 (sec. 4.6, 4.9) from scipy
    plant = PlantParams.from_vehicle(vehicle)
    a, W = vehicle.metacentric_height, vehicle.W
    Mr, Dr = vehicle.M[3:, 3:], vehicle.D[3:, 3:]
    G = np.diag([a * W, a * W, 0.0])
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(Mr, G), -np.linalg.solve(Mr, Dr)]])
    lam = eig(A)[0]
    osc = lam[np.abs(lam.imag) > 1e-6]
    sim = VehicleModel(plant, eta0=[0, 0, 0, 0.02, 0.0, 0.0])
    dt = 0.002
    phi = []
    for _ in range(6000):
        sim.step(np.zeros(8), dt)
        phi.append(sim.x[3])
    phi = np.array(phi)
    crossings = np.where(np.diff(np.sign(phi)) != 0)[0]
    period = 2 * np.mean(np.diff(crossings)) * dt
    wd = [abs(l.imag) for l in osc]
    # roll mode: the one whose damped frequency matches; roll and pitch modes differ by M44/M55
    assert min(abs(2 * math.pi / period - w) for w in wd) < 0.01 * min(wd)
    # amplitude decays by exp(-zeta wn T) per period: compare with the mode's real part
    peaks = [np.abs(phi[crossings[i]:crossings[i + 1]]).max() for i in range(len(crossings) - 1)]
    ratio = peaks[2] / peaks[0]
    roll_mode = min(osc, key=lambda l: abs(abs(l.imag) - 2 * math.pi / period))
    assert ratio == pytest.approx(math.exp(roll_mode.real * period), rel=0.03)


def test_thruster_lag_saturation_and_failure(vehicle):
    plant = PlantParams.from_vehicle(vehicle, failed=[3])
    sim = VehicleModel(plant)
    u = np.array([10.0, 100.0, -100.0, 20.0, 0.0, 0.0, 0.0, 0.0])
    t = 0.0
    for _ in range(20):
        sim.step(u, 0.02)
        t += 0.02
    expected = np.clip(u, -29.4, 34.8) * (1 - math.exp(-t / 0.4))
    expected[3] = 0.0
    np.testing.assert_allclose(sim.forces, expected, rtol=1e-6, atol=1e-9)
    for _ in range(500):
        sim.step(u, 0.02)
    assert sim.forces[1] == pytest.approx(34.8, rel=1e-6)
    assert sim.forces[2] == pytest.approx(-29.4, rel=1e-6)
    no_lag = VehicleModel(PlantParams.from_vehicle(vehicle, thruster_lag=False, saturate=False))
    no_lag.step(u, 0.02)
    np.testing.assert_array_equal(no_lag.forces, u)


def test_a_step_is_the_classical_rk4_of_eq_4_9_bit_for_bit(vehicle):
    """VehicleModel.step (its RK4 stages on lists of floats) against the textbook RK4 of
    :func:`dynamics` with the command held over the step (rk4_step): the same numbers, bit for
    bit, from random states, commands beyond the limits and a slow bias."""
    plant = PlantParams.from_vehicle(vehicle, alpha=0.2, bias=[1, -2, 3, 0.1, -0.2, 0.3],
                                     bias_slow=[0, 4, 0, 0, 0, 0.5], bias_period=30.0)
    rng = np.random.default_rng(11)
    for k in range(20):
        x = np.concatenate((rng.normal(size=6) * 0.3, rng.normal(size=6), rng.normal(size=8) * 10))
        u = rng.normal(size=8) * 40
        sim = VehicleModel(plant, eta0=x[:6], nu0=x[6:12], f0=x[12:])
        sim.t = 0.37 * k
        got = sim.step(u, 0.02)
        want = rk4_step(dynamics, 0.37 * k, x, u, 0.02, plant)
        np.testing.assert_array_equal(got, want)


def test_deterministic_and_inputs_untouched(vehicle):
    plant = PlantParams.from_vehicle(vehicle, bias=[1, 0, 0, 0, 0, 0.2])
    u = np.linspace(-5, 5, 8)
    u_copy = u.copy()
    runs = []
    for _ in range(2):
        sim = VehicleModel(plant, eta0=[0, 0, 1, 0, 0, 0.3])
        x0 = sim.x.copy()
        xdot = dynamics(0.0, x0, u, plant)
        np.testing.assert_array_equal(sim.x, x0)
        for _ in range(100):
            sim.step(u, 0.02)
        runs.append(sim.x.copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(u, u_copy)
    assert xdot.shape == (20,)


@pytest.mark.parametrize("bad", [dict(bias=[1, 2]), dict(bias=[np.nan] * 6), dict(failed=[8]),
                                 dict(bias_slow=[1, 0, 0, 0, 0, 0]),
                                 dict(bias_slow=[1, 0, 0, 0, 0, 0], bias_period=-5.0)])
def test_bad_plant_arguments(vehicle, bad):
    with pytest.raises(ValueError):
        PlantParams.from_vehicle(vehicle, **bad)


def test_bad_command_rejected(vehicle):
    sim = VehicleModel(PlantParams.from_vehicle(vehicle))
    with pytest.raises(ValueError, match="thruster command"):
        sim.step(np.full(8, np.nan), 0.02)
    with pytest.raises(ValueError, match="eta0"):
        VehicleModel(PlantParams.from_vehicle(vehicle), eta0=[0, 0])


def test_time_constant_override(vehicle):
    # the scenario's thruster time constant replaces the vehicle's: f = u (1 - exp(-t / T))
    for T in (0.1, 1.2):
        sim = VehicleModel(PlantParams.from_vehicle(vehicle, time_constant=T))
        u = np.full(8, 10.0)
        for _ in range(25):
            sim.step(u, 0.02)
        np.testing.assert_allclose(sim.forces, 10.0 * (1 - math.exp(-0.5 / T)), rtol=1e-6)
    zero = VehicleModel(PlantParams.from_vehicle(vehicle, time_constant=0.0))
    zero.step(np.full(8, 50.0), 0.02)
    np.testing.assert_array_equal(zero.forces, np.full(8, 34.8))   # no lag, still saturated
    with pytest.raises(ValueError, match="time_constant"):
        PlantParams.from_vehicle(vehicle, time_constant=-1.0)
