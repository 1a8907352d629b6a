"""6-DOF vehicle model (thesis eq. 4.9) with thruster lag and saturation, integrated with fixed-step RK4:
the simulated plant. Its kinematics and restoring forces are :mod:`vortex_common.model`'s.

State vector ``x`` (12 + m,): ``eta`` (6,) NED pose [x, y, z, phi, theta, psi] [m, rad],
``nu`` (6,) body velocity [u, v, w, p, q, r] [m/s, rad/s] (FRD body frame), and the m actual
thruster forces ``f`` [N]. Input ``u`` (m,): commanded thruster forces [N].
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from vortex_common.model import kinematics_terms, restoring_coefficients, restoring_terms
from vortex_control.vehicle import VehicleParams


@dataclass(frozen=True)
class PlantParams:
    """Everything the simulated plant needs; build it with :meth:`from_vehicle`.

    Attributes
    ----------
    M, D : (6, 6) ndarray     plant mass and damping (possibly scaled by 1 + alpha, eq. 7.1)
    Minv : (6, 6) ndarray     inverse of M
    W, B : float              weight, buoyancy [N]
    r_g, r_b : (3,) ndarray   centres of gravity and buoyancy [m]
    T : (6, m) ndarray        thrust configuration matrix
    f_min, f_max : (m,) ndarray  thruster force limits [N]
    time_constant : float     thruster lag [s]; 0 means no lag (force = saturated command)
    saturate : bool           clip commands to [f_min, f_max]
    bias : (6,) ndarray       constant body-frame bias wrench b [N, N m] (eq. 4.9b)
    bias_slow : (6,) ndarray  amplitude of a slowly varying bias added to it,
                              b(t) = bias + bias_slow sin(bias_omega t) [N, N m]
    bias_omega : float        its angular frequency [rad/s]
    health : (m,) ndarray     1 for a working thruster, 0 for a failed one (produces no force)
    """

    M: np.ndarray
    D: np.ndarray
    Minv: np.ndarray
    W: float
    B: float
    r_g: np.ndarray
    r_b: np.ndarray
    T: np.ndarray
    f_min: np.ndarray
    f_max: np.ndarray
    time_constant: float
    saturate: bool
    bias: np.ndarray
    bias_slow: np.ndarray
    bias_omega: float
    health: np.ndarray
    #: (12 + m, 20 + 2m): everything linear in (4.9) and the thruster lag, computed once, so that
    #: x_dot = K_lin @ [J(eta) nu, f, nu, g(eta), f_ss, 1, sin(w_b t)] with f_ss the settled forces
    K_lin: np.ndarray
    #: constants of g(eta), see :func:`restoring_coefficients`
    g_coeffs: tuple[float, float, float, float]
    #: whether some thruster is marked failed (health 0)
    any_failed: bool

    @classmethod
    def from_vehicle(cls, vehicle: VehicleParams, *, alpha: float = 0.0,
                     bias: Sequence[float] | None = None, bias_slow: Sequence[float] | None = None,
                     bias_period: float = 0.0, thruster_lag: bool = True, saturate: bool = True,
                     failed: Sequence[int] = (),
                     time_constant: float | None = None) -> "PlantParams":
        """Plant from the vehicle description.

        Parameters
        ----------
        alpha : model error factor of eq. (7.1): plant M, D = (1 + alpha) times the estimates
        bias : (6,) constant bias wrench b [N, N m]; default zero
        bias_slow, bias_period : (6,) amplitude [N, N m] and period [s] of a slow sinusoidal
            bias on top of it (a current that turns, a tether that drags); default none
        thruster_lag : first-order lag with the thruster time constant (else none)
        time_constant : that time constant [s] (>= 0, 0 = no lag); default the vehicle's
        saturate : clip thruster commands to their limits
        failed : indices of failed thrusters (no force)
        """
        plant = vehicle.with_model_error(alpha) if alpha else vehicle
        b = np.zeros(6) if bias is None else np.array(bias, dtype=float)
        if b.shape != (6,) or not np.all(np.isfinite(b)):
            raise ValueError(f"bias: expected 6 finite numbers, got {bias!r}")
        b_slow = np.zeros(6) if bias_slow is None else np.array(bias_slow, dtype=float)
        if b_slow.shape != (6,) or not np.all(np.isfinite(b_slow)):
            raise ValueError(f"bias_slow: expected 6 finite numbers, got {bias_slow!r}")
        if np.any(b_slow) and not (math.isfinite(bias_period) and bias_period > 0.0):
            raise ValueError(f"bias_period: must be > 0 with a slow bias, got {bias_period!r}")
        omega_b = 2.0 * math.pi / bias_period if np.any(b_slow) else 0.0
        th = vehicle.thrusters
        health = np.ones(th.count)
        for j in failed:
            if not 0 <= int(j) < th.count:
                raise ValueError(f"failed thruster index {j} out of range 0..{th.count - 1}")
            health[int(j)] = 0.0
        Minv = np.linalg.inv(plant.M)
        m = th.count
        if time_constant is not None and not (math.isfinite(time_constant) and time_constant >= 0.0):
            raise ValueError(f"time_constant: must be a finite number >= 0 [s], got {time_constant!r}")
        tc = (th.time_constant if time_constant is None else float(time_constant)) if thruster_lag else 0.0
        # columns: eta_dot (6) | f (m) | nu (6) | g (6) | f_ss (m) | 1 | sin(w_b t); rows: eta | nu | f
        cf, cn, cg, cs = 6, 6 + m, 12 + m, 18 + m
        K_lin = np.zeros((12 + m, 20 + 2 * m))
        K_lin[:6, :6] = np.eye(6)                                 # (4.9a), computed in scalars
        K_lin[6:12, cn:cn + 6] = -Minv @ plant.D                 # (4.9b) M nu_dot = ... - D nu
        K_lin[6:12, cg:cg + 6] = -Minv                           # ... - g(eta)
        K_lin[6:12, -2] = Minv @ b                               # ... + b
        K_lin[6:12, -1] = Minv @ b_slow                          # ... + b_slow sin(w_b t)
        if tc > 0.0:
            K_lin[6:12, cf:cf + m] = Minv @ th.T                 # ... + T f, f the lagged forces
            K_lin[12:, cf:cf + m] = -np.eye(m) / tc              # f_dot = (f_ss - f) / T_thr
            K_lin[12:, cs:cs + m] = np.eye(m) / tc
        else:
            K_lin[6:12, cs:cs + m] = Minv @ th.T                 # no lag: f = f_ss
        return cls(M=plant.M, D=plant.D, Minv=Minv, W=plant.W, B=plant.B,
                   r_g=plant.r_g, r_b=plant.r_b, T=th.T, f_min=th.f_min, f_max=th.f_max,
                   time_constant=tc,
                   saturate=saturate, bias=b, bias_slow=b_slow, bias_omega=omega_b, health=health, K_lin=K_lin,
                   g_coeffs=restoring_coefficients(plant.W, plant.B, plant.r_g, plant.r_b),
                   any_failed=bool(health.min() < 1.0))

    @property
    def n_thrusters(self) -> int:
        return self.T.shape[1]

    @property
    def n_states(self) -> int:
        return 12 + self.T.shape[1]


def commanded_force(u: np.ndarray, params: PlantParams) -> np.ndarray:
    """The force a thruster settles to under command ``u``: saturated, zero if failed [N]."""
    f = np.minimum(np.maximum(u, params.f_min), params.f_max) if params.saturate else u
    return f * params.health if params.any_failed else f


def dynamics(t: float, x: np.ndarray, u: np.ndarray, params: PlantParams) -> np.ndarray:
    """x_dot = f(t, x, u): eq. (4.9) with thruster lag f_dot = (sat(u) - f) / T_thr.

    Parameters
    ----------
    t : float                 time [s] (unused: the plant is time-invariant)
    x : (12 + m,) ndarray     state [eta, nu, f]
    u : (m,) ndarray          commanded thruster forces [N]

    Returns
    -------
    (12 + m,) ndarray, a new array (inputs are not modified).
    """
    return settled_dynamics(t, x, commanded_force(u, params), params)


def settled_dynamics(t: float, x: np.ndarray, f_ss: np.ndarray, params: PlantParams) -> np.ndarray:
    """:func:`dynamics` given ``f_ss = commanded_force(u)``, the forces the thrusters settle to.

    The integrator holds u over a step, so the saturation is applied once per step, not per stage.
    """
    return _x_dot(t, x.tolist(), f_ss.tolist(), params)


def _x_dot(t: float, state: list[float], f_ss: list[float], params: PlantParams) -> np.ndarray:
    """:func:`settled_dynamics` of the state and settled forces as lists of floats."""
    nu = state[6:12]
    phi, theta, psi = state[3:6]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    eta_dot = kinematics_terms(cf, sf, ct, st, math.cos(psi), math.sin(psi), nu)  # (4.9a)
    g = restoring_terms(cf, sf, ct, st, params.g_coeffs)
    # The nonlinear terms J(eta) nu and g(eta) are computed in scalars above; (4.9b)
    # M nu_dot + D nu + g(eta) = T f + b and the lag f_dot = (f_ss - f) / T_thr are linear in
    # them and the state: one product with the precomputed K_lin.
    slow = math.sin(params.bias_omega * t)
    return params.K_lin.dot(np.array(eta_dot + state[12:] + nu + g + f_ss + [1.0, slow]))


def rk4_step(f: Callable[[float, np.ndarray, np.ndarray, PlantParams], np.ndarray], t: float,
             x: np.ndarray, u: np.ndarray, dt: float, params: PlantParams) -> np.ndarray:
    """One classical Runge-Kutta step of ``x_dot = f(t, x, u, params)`` with ``u`` held constant
    (the textbook form: test_model.py holds :meth:`VehicleModel.step` equal to it bit for bit)."""
    k1 = f(t, x, u, params)
    k2 = f(t + 0.5 * dt, x + 0.5 * dt * k1, u, params)
    k3 = f(t + 0.5 * dt, x + 0.5 * dt * k2, u, params)
    k4 = f(t + dt, x + dt * k3, u, params)
    return x + (dt / 6.0) * (k1 + k4 + 2.0 * (k2 + k3))


def _rk4_settled(t: float, x: np.ndarray, f_ss: np.ndarray, dt: float,
                 params: PlantParams) -> np.ndarray:
    """:func:`rk4_step` of :func:`settled_dynamics`, the same operations in the same order, with
    the stages' states as lists of floats (a 20-vector costs numpy more per call than its
    arithmetic)."""
    state, f = x.tolist(), f_ss.tolist()
    half = 0.5 * dt
    k1 = _x_dot(t, state, f, params)
    k2 = _x_dot(t + half, [a + half * b for a, b in zip(state, k1.tolist())], f, params)
    k3 = _x_dot(t + half, [a + half * b for a, b in zip(state, k2.tolist())], f, params)
    k4 = _x_dot(t + dt, [a + dt * b for a, b in zip(state, k3.tolist())], f, params)
    return x + (dt / 6.0) * (k1 + k4 + 2.0 * (k2 + k3))


class VehicleModel:
    """Fixed-step, deterministic simulator of the plant; holds only the state.

    Parameters
    ----------
    params : PlantParams
    eta0 : (6,) initial pose [m, rad]; nu0 : (6,) initial velocity; f0 : (m,) initial forces
    """

    def __init__(self, params: PlantParams, eta0: Sequence[float] | None = None,
                 nu0: Sequence[float] | None = None, f0: Sequence[float] | None = None) -> None:
        self.params = params
        m = params.n_thrusters
        parts = []
        for name, v, n in (("eta0", eta0, 6), ("nu0", nu0, 6), ("f0", f0, m)):
            a = np.zeros(n) if v is None else np.array(v, dtype=float)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ValueError(f"{name}: expected {n} finite numbers, got {v!r}")
            parts.append(a)
        self.x = np.concatenate(parts)
        self.t = 0.0
        # Thruster failures at run time (vortex_sim.faults): force limits scaled by limit_j
        # (0: dead), or stuck at a force; none until set_thruster_fault.
        self._limit = np.ones(m)
        self._stuck = np.full(m, np.nan)
        self._faulty = False

    def set_thruster_fault(self, j: int, *, limit: float | None = None,
                           stuck: float | None = None) -> None:
        """From now on thruster ``j`` produces at most ``limit`` times its force limits (0: no
        force), or holds the force ``stuck`` [N] whatever it is commanded. The actual force
        still follows the thruster lag."""
        m = self.params.n_thrusters
        if not 0 <= j < m:
            raise ValueError(f"thruster {j} is out of range 0..{m - 1}")
        if (limit is None) == (stuck is None):
            raise ValueError("set_thruster_fault: give either limit or stuck")
        if limit is not None:
            if not 0.0 <= limit <= 1.0:
                raise ValueError(f"limit: must be in [0, 1], got {limit}")
            self._limit[j], self._stuck[j] = limit, np.nan
        else:
            if not math.isfinite(stuck):
                raise ValueError(f"stuck: must be finite, got {stuck}")
            self._limit[j], self._stuck[j] = 1.0, stuck
        self._faulty = True

    def _faulted(self, f_ss: np.ndarray) -> np.ndarray:
        p = self.params
        f = np.minimum(np.maximum(f_ss, p.f_min * self._limit), p.f_max * self._limit)
        return np.where(np.isnan(self._stuck), f, self._stuck)

    @property
    def eta(self) -> np.ndarray:
        """(6,) pose [x, y, z, phi, theta, psi] (a copy)."""
        return self.x[:6].copy()

    @property
    def nu(self) -> np.ndarray:
        """(6,) body velocity [u, v, w, p, q, r] (a copy)."""
        return self.x[6:12].copy()

    @property
    def forces(self) -> np.ndarray:
        """(m,) actual thruster forces [N] (with no lag: the last saturated command)."""
        return self.x[12:].copy()

    def step(self, u: np.ndarray, dt: float) -> np.ndarray:
        """Advance by ``dt`` [s] with thruster commands ``u`` (m,) [N] held; returns the new state."""
        u = np.asarray(u, dtype=float)
        # (each value on its own: a sum of eight finite 1e308 overflows to inf)
        if u.shape != (self.params.n_thrusters,) or not all(map(math.isfinite, u.tolist())):
            raise ValueError(f"thruster command: expected {self.params.n_thrusters} finite "
                             f"numbers, got {u!r}")
        f_ss = commanded_force(u, self.params)
        if self._faulty:
            f_ss = self._faulted(f_ss)
        x = _rk4_settled(self.t, self.x, f_ss, dt, self.params)
        if self.params.time_constant <= 0.0:
            x[12:] = f_ss
        self.x = x
        self.t += dt
        return x.copy()
