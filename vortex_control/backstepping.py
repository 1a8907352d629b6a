"""Backstepping maneuvering controller for surge, sway and yaw (thesis sec. 6.4, eqs. 6.15-6.22).

Control design model (3.3): eta_dot = R(psi) nu, M nu_dot + D nu = tau + b with eta = [x, y, psi]
(NED), nu = [u, v, r] (body), tau = [X, Y, N]. The law needs the path references of (6.9):
eta_d, eta_d^s, eta_d^{s^2}, the speed assignment v_s, v_s^s, v_s^t and the path speed
s_dot = v_s + omega (6.20).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np

from vortex_common.angles import wrap_to_pi

#: S of sec. 6.4: R(psi)' = r R(psi) S, so d/dt R(psi)^T = -r S R(psi)^T.
S = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


class ControllerError(ValueError):
    """Bad controller gains or a non-finite input to the control law."""


def _positive_diag(values: Sequence[float], name: str, allow_zero: bool = False) -> np.ndarray:
    a = np.array(values, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ControllerError(f"{name}: expected 3 finite numbers (surge, sway, yaw), got {values!r}")
    if np.any(a < 0.0) or (not allow_zero and np.any(a == 0.0)):
        raise ControllerError(f"{name}: must be {'>= 0' if allow_zero else '> 0'}, got {a.tolist()}")
    return np.diag(a)


@dataclass(frozen=True)
class BacksteppingGains:
    """Gains of (6.16) and (6.22).

    Attributes
    ----------
    K1 : (3, 3) ndarray  diagonal > 0, step-1 gain [1/s]
    K2 : (3, 3) ndarray  diagonal > 0, step-2 gain [N s/m, N m s/rad]
    kappa : float        > 0, Young's-inequality weight of step 1 (K1~ = K1 + kappa I,
                         K2~ = K2 + I/(4 kappa))
    Ki : (3, 3) ndarray  diagonal >= 0, integral gain on xi = int z2 dt (6.21) [N/m, N m/rad]
    xi_max : (3,) ndarray  anti-windup: |xi_j| is held at or below xi_max_j [m, rad]
    """

    K1: np.ndarray
    K2: np.ndarray
    kappa: float
    Ki: np.ndarray
    xi_max: np.ndarray

    def __post_init__(self) -> None:
        for name in ("K1", "K2", "Ki"):
            K = getattr(self, name)
            if K.shape != (3, 3) or np.any(K != np.diag(np.diag(K))):
                raise ControllerError(f"{name}: must be a diagonal 3x3 matrix (sec. 6.4)")

    @classmethod
    def from_values(cls, K1: Sequence[float], K2: Sequence[float], kappa: float,
                    Ki: Sequence[float] = (0.0, 0.0, 0.0),
                    xi_max: Sequence[float] = (math.inf, math.inf, math.inf)) -> "BacksteppingGains":
        """Checked gains from diagonals; raises ControllerError naming the bad gain."""
        if not (isinstance(kappa, (int, float)) and math.isfinite(kappa) and kappa > 0.0):
            raise ControllerError(f"kappa: must be a finite number > 0, got {kappa!r}")
        xm = np.array(xi_max, dtype=float).reshape(-1)
        if xm.shape != (3,) or np.any(np.isnan(xm)) or np.any(xm <= 0.0):
            raise ControllerError(f"xi_max: expected 3 numbers > 0, got {xi_max!r}")
        return cls(K1=_positive_diag(K1, "K1"), K2=_positive_diag(K2, "K2"), kappa=float(kappa),
                   Ki=_positive_diag(Ki, "Ki", allow_zero=True), xi_max=xm)

    @cached_property
    def K1_tilde(self) -> np.ndarray:
        """K1 + kappa I (sec. 6.4, step 1)."""
        return self.K1 + self.kappa * np.eye(3)

    @cached_property
    def K2_tilde(self) -> np.ndarray:
        """K2 + I / (4 kappa) (sec. 6.4, step 2)."""
        return self.K2 + np.eye(3) / (4.0 * self.kappa)

    @cached_property
    def k1_tilde(self) -> tuple[float, float, float]:
        """Diagonal of K1~ as floats (the control law's hot path)."""
        return tuple(float(k) for k in np.diag(self.K1_tilde))

    @cached_property
    def k2_tilde(self) -> tuple[float, float, float]:
        """Diagonal of K2~ as floats."""
        return tuple(float(k) for k in np.diag(self.K2_tilde))

    @cached_property
    def ki(self) -> tuple[float, float, float]:
        """Diagonal of Ki as floats."""
        return tuple(float(k) for k in np.diag(self.Ki))

    @cached_property
    def has_integral(self) -> bool:
        """Whether Ki is nonzero (integral action on)."""
        return bool(np.any(self.Ki))


@dataclass(frozen=True)
class PathReference:
    """The guidance outputs of (6.9) the control law needs, all in NED [x, y, psi].

    Attributes
    ----------
    eta_d, eta_d_s, eta_d_s2 : (3,) ndarray  eta_d and its first two derivatives w.r.t. s
    v_s, v_s_s, v_s_t : float                speed assignment, dv_s/ds, dv_s/dt [1/s, 1/s, 1/s^2]
    s_dot : float                            path speed v_s + omega (6.20) [1/s]
    """

    eta_d: np.ndarray
    eta_d_s: np.ndarray
    eta_d_s2: np.ndarray
    v_s: float
    v_s_s: float
    v_s_t: float
    s_dot: float


@dataclass(frozen=True)
class ControlOutput:
    """One evaluation of the control law.

    tau : (3,) body force and moment [X, Y, N] (6.22); z1, z2 : (3,) error states (6.15, 6.17);
    alpha1, alpha1_dot : (3,) virtual control (6.16) and its time derivative; xi_dot : (3,) = z2 (6.21)
    """

    tau: np.ndarray
    z1: np.ndarray
    z2: np.ndarray
    alpha1: np.ndarray
    alpha1_dot: np.ndarray
    xi_dot: np.ndarray


def control_law(eta: np.ndarray, nu: np.ndarray, xi: np.ndarray, ref: PathReference,
                M: np.ndarray, D: np.ndarray, gains: BacksteppingGains) -> ControlOutput:
    """Evaluate (6.15)-(6.22).

    Parameters
    ----------
    eta : (3,) [x, y, psi] NED pose [m, m, rad]
    nu : (3,) [u, v, r] body velocity [m/s, m/s, rad/s]
    xi : (3,) integral state [m, m, rad]
    ref : PathReference
    M, D : (3, 3) control design model mass and damping
    gains : BacksteppingGains (diagonal K1, K2, Ki)

    The 3-vectors are handled as scalars: this runs at 50 Hz on the vehicle's computer, and
    a dozen numpy calls on 3-vectors cost more than the arithmetic. Each line keeps the name
    and equation of the matrix form in its comment.
    """
    x, y, psi = eta.tolist()
    u, v, r = nu.tolist()
    c, s = math.cos(psi), math.sin(psi)
    xd, yd, psid = ref.eta_d.tolist()
    xs, ys, psis = ref.eta_d_s.tolist()
    xss, yss, psiss = ref.eta_d_s2.tolist()
    v_s, v_s_s, v_s_t, s_dot = ref.v_s, ref.v_s_s, ref.v_s_t, ref.s_dot
    k1, k2, k3 = gains.k1_tilde          # diag(K1 + kappa I)
    ex, ey = x - xd, y - yd
    # (6.15) z1 = R^T (eta - eta_d), heading error wrapped onto the circle
    z1x, z1y, z1p = c * ex + s * ey, -s * ex + c * ey, wrap_to_pi(psi - psid)
    # R^T eta_d^s and R^T eta_d^{s^2}
    tx, ty, tp = c * xs + s * ys, -s * xs + c * ys, psis
    t2x, t2y, t2p = c * xss + s * yss, -s * xss + c * yss, psiss
    # (6.16) alpha1 = -K1~ z1 + R^T eta_d^s v_s
    a1x, a1y, a1p = -k1 * z1x + tx * v_s, -k2 * z1y + ty * v_s, -k3 * z1p + tp * v_s
    # (6.17) z2 = nu - alpha1
    z2x, z2y, z2p = u - a1x, v - a1y, r - a1p
    # (6.18) sigma1 = r K1~ S z1 - K1~ nu - r S R^T eta_d^s v_s + R^T eta_d^s v_s^t, S z = (-z_y, z_x, 0)
    sgx = -r * k1 * z1y - k1 * u + r * ty * v_s + tx * v_s_t
    sgy = r * k2 * z1x - k2 * v - r * tx * v_s + ty * v_s_t
    sgp = -k3 * r + tp * v_s_t
    # (6.19) alpha1^s = K1~ R^T eta_d^s + R^T eta_d^{s^2} v_s + R^T eta_d^s v_s^s
    asx = k1 * tx + t2x * v_s + tx * v_s_s
    asy = k2 * ty + t2y * v_s + ty * v_s_s
    asp = k3 * tp + t2p * v_s + tp * v_s_s
    # alpha1_dot = sigma1 + alpha1^s s_dot
    adx, ady, adp = sgx + asx * s_dot, sgy + asy * s_dot, sgp + asp * s_dot
    # (6.22) tau = -K2~ z2 - Ki xi + D alpha1 + M alpha1_dot
    q1, q2, q3 = gains.k2_tilde
    i1, i2, i3 = gains.ki
    x1, x2, x3 = xi.tolist()
    (d11, d12, d13), (d21, d22, d23), (d31, d32, d33) = D.tolist()
    (m11, m12, m13), (m21, m22, m23), (m31, m32, m33) = M.tolist()
    tau = (d11 * a1x + d12 * a1y + d13 * a1p + m11 * adx + m12 * ady + m13 * adp - q1 * z2x - i1 * x1,
           d21 * a1x + d22 * a1y + d23 * a1p + m21 * adx + m22 * ady + m23 * adp - q2 * z2y - i2 * x2,
           d31 * a1x + d32 * a1y + d33 * a1p + m31 * adx + m32 * ady + m33 * adp - q3 * z2p - i3 * x3)
    rows = np.array((tau, (z1x, z1y, z1p), (z2x, z2y, z2p), (a1x, a1y, a1p), (adx, ady, adp)))
    return ControlOutput(tau=rows[0], z1=rows[1], z2=rows[2], alpha1=rows[3],
                         alpha1_dot=rows[4], xi_dot=rows[2])


def lyapunov_V2(z1: np.ndarray, z2: np.ndarray, xi_tilde: np.ndarray, M: np.ndarray,
                Ki: np.ndarray) -> float | np.ndarray:
    """V2 = 1/2 z1'z1 + 1/2 z2' M z2 + 1/2 xi~' Ki xi~ (sec. 6.4, step 2), xi~ = xi - Ki^-1 b.

    z1, z2, xi_tilde are (3,) for one value or (N, 3) for N values (returns (N,)).
    """
    V = 0.5 * (np.einsum("...i,...i->...", z1, z1) + np.einsum("...i,ij,...j->...", z2, M, z2)
               + np.einsum("...i,ij,...j->...", xi_tilde, Ki, xi_tilde))
    return float(V) if np.ndim(V) == 0 else V


class BacksteppingController:
    """The control law plus its integral state xi (6.21), integrated by forward Euler.

    Parameters
    ----------
    M, D : (3, 3) control design model (the estimates, sec. 3.2.1)
    gains : BacksteppingGains
    """

    def __init__(self, M: np.ndarray, D: np.ndarray, gains: BacksteppingGains) -> None:
        M = np.array(M, dtype=float)
        D = np.array(D, dtype=float)
        if M.shape != (3, 3) or D.shape != (3, 3):
            raise ControllerError(f"M and D must be 3x3, got {M.shape} and {D.shape}")
        if not (np.all(np.isfinite(M)) and np.all(np.isfinite(D))):
            raise ControllerError("M and D must be finite")
        if np.linalg.eigvalsh(0.5 * (M + M.T)).min() <= 0.0:
            raise ControllerError("M must be positive definite")
        self.M = M
        self.D = D
        self.gains = gains
        self.xi = np.zeros(3)

    def reset(self) -> None:
        """Zero the integral state."""
        self.xi = np.zeros(3)

    def compute(self, eta: np.ndarray, nu: np.ndarray, ref: PathReference) -> ControlOutput:
        """tau for the current state with the current xi (does not advance xi)."""
        # each value on its own (a sum of large finite values overflows to inf)
        if not all(map(math.isfinite, eta.tolist() + nu.tolist())):
            raise ControllerError("non-finite pose or velocity")
        return control_law(eta, nu, self.xi, ref, self.M, self.D, self.gains)

    def integrate(self, out: ControlOutput, dt: float) -> None:
        """xi <- xi + dt z2 (6.21), held within +-xi_max (anti-windup)."""
        if self.gains.has_integral:
            # (on floats: np.clip costs more than the three clamps)
            self.xi = np.array([min(max(x + dt * z, -b), b) for x, z, b in
                                zip(self.xi.tolist(), out.xi_dot.tolist(),
                                    self.gains.xi_max.tolist())])
