"""Depth control (thesis sec. 3.5.4, CDM 3.4) and level hold of roll and pitch.

Depth: a third-order reference model low-pass filters the commanded depth r into z_d, z_d_dot,
z_d_ddot; a PID with velocity and acceleration feedforward from the heave CDM
M33 w_dot + D33 w = tau_heave + b3 tracks it. Roll and pitch are held level with a PD, so that
the 3-DOF maneuvering model's assumption phi = theta = 0 (sec. 3.2.1) holds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class DepthControlError(ValueError):
    """Bad depth-controller parameters or input."""


def _check(name: str, value: float, *, positive: bool = False) -> float:
    x = float(value)
    if not math.isfinite(x) or x < 0.0 or (positive and x == 0.0):
        raise DepthControlError(f"{name}: must be a finite number {'> 0' if positive else '>= 0'}, "
                                f"got {value!r}")
    return x


@dataclass(frozen=True)
class DepthParams:
    """Depth reference model and PID.

    Attributes
    ----------
    omega_ref : float   reference-model natural frequency [rad/s] (> 0)
    zeta_ref : float    reference-model relative damping (> 0)
    Kp : float          proportional gain [N/m]
    Ki : float          integral gain [N/(m s)]
    Kd : float          derivative gain [N s/m]
    M33, D33 : float    heave mass [kg] and damping [N s/m] of the CDM (3.4) for the feedforward
    integral_limit : float  anti-windup bound on |Ki * int z~ dt| [N]
    """

    omega_ref: float
    zeta_ref: float
    Kp: float
    Ki: float
    Kd: float
    M33: float
    D33: float
    integral_limit: float = 40.0

    def __post_init__(self) -> None:
        _check("omega_ref", self.omega_ref, positive=True)
        _check("zeta_ref", self.zeta_ref, positive=True)
        for name in ("Kp", "Ki", "Kd", "M33", "D33"):
            _check(name, getattr(self, name))
        _check("integral_limit", self.integral_limit, positive=True)


class DepthReferenceModel:
    """Third-order reference model (Fossen 2011 eq. 12.13), exact zero-order-hold discretisation.

    z_d''' + (2 zeta + 1) w z_d'' + (2 zeta + 1) w^2 z_d' + w^3 z_d = w^3 r: the cascade of
    w/(s + w) and w^2/(s^2 + 2 zeta w s + w^2), the h_lp of sec. 3.5.4. State [z_d, z_d_dot, z_d_ddot].
    """

    def __init__(self, omega: float, zeta: float, dt: float, z0: float = 0.0) -> None:
        w = _check("omega_ref", omega, positive=True)
        z = _check("zeta_ref", zeta, positive=True)
        dt = _check("dt", dt, positive=True)
        A = np.array([[0.0, 1.0, 0.0],
                      [0.0, 0.0, 1.0],
                      [-w ** 3, -(2 * z + 1) * w ** 2, -(2 * z + 1) * w]])
        Bv = np.array([0.0, 0.0, w ** 3])
        # ZOH: [Ad Bd; 0 1] = expm([A B; 0 0] dt). Imported where it is used: the processes that
        # import this module and never build the model (perception, the simulator) then need
        # no scipy.linalg.
        from scipy.linalg import expm
        big = np.zeros((4, 4))
        big[:3, :3] = A
        big[:3, 3] = Bv
        E = expm(big * dt)
        self._AB = tuple(tuple(row) for row in E[:3, :].tolist())   # rows of [Ad | Bd]
        self.dt = dt
        self.x = (float(z0), 0.0, 0.0)

    def reset(self, z0: float) -> None:
        """Start at rest at depth z0 [m]."""
        self.x = (float(z0), 0.0, 0.0)

    def step(self, r: float) -> tuple[float, float, float]:
        """Advance one dt towards commanded depth ``r`` [m]; returns (z_d, z_d_dot, z_d_ddot).

        x_{k+1} = Ad x_k + Bd r, written out (three rows of four products).
        """
        if not math.isfinite(r):
            raise DepthControlError(f"commanded depth must be finite, got {r!r}")
        x0, x1, x2 = self.x
        self.x = tuple(a0 * x0 + a1 * x1 + a2 * x2 + b * r for a0, a1, a2, b in self._AB)
        return self.x


class DepthController:
    """PID with acceleration feedforward on heave (sec. 3.5.4).

    tau_heave = M33 z_d_ddot + D33 z_d_dot - Kp z~ - Kd z~_dot - Ki int z~ dt, with z~ = z - z_d
    (NED: z positive down). The feedforward inverts the CDM (3.4) along the reference so that
    the PID only corrects errors.
    """

    def __init__(self, params: DepthParams, dt: float, z0: float = 0.0) -> None:
        self.params = params
        self.reference = DepthReferenceModel(params.omega_ref, params.zeta_ref, dt, z0)
        self.dt = dt
        self.integral = 0.0

    def reset(self, z0: float) -> None:
        self.reference.reset(z0)
        self.integral = 0.0

    def step(self, r: float, z: float, z_dot: float) -> tuple[float, tuple[float, float, float]]:
        """One control period.

        Parameters
        ----------
        r : commanded depth [m]; z : measured depth [m]; z_dot : measured NED vertical speed [m/s]

        Returns
        -------
        tau_heave : float  body heave force [N] (phi, theta ~ 0)
        zd : (z_d, z_d_dot, z_d_ddot)  the reference used [m, m/s, m/s^2]
        """
        if not (math.isfinite(z) and math.isfinite(z_dot)):
            raise DepthControlError("non-finite depth or vertical speed")
        p = self.params
        zd = self.reference.step(r)
        z_err = z - zd[0]
        z_err_dot = z_dot - zd[1]
        if p.Ki > 0.0:
            limit = p.integral_limit / p.Ki
            self.integral = min(max(self.integral + z_err * self.dt, -limit), limit)
        tau = (p.M33 * zd[2] + p.D33 * zd[1]
               - p.Kp * z_err - p.Kd * z_err_dot - p.Ki * self.integral)
        return tau, zd


@dataclass(frozen=True)
class LevelParams:
    """PD gains that hold roll and pitch at zero: tau = -Kp angle - Kd rate [N m/rad, N m s/rad]."""

    Kp_roll: float
    Kd_roll: float
    Kp_pitch: float
    Kd_pitch: float

    def __post_init__(self) -> None:
        for name in ("Kp_roll", "Kd_roll", "Kp_pitch", "Kd_pitch"):
            _check(name, getattr(self, name))


def level_hold(phi: float, theta: float, p: float, q: float, gains: LevelParams) -> tuple[float, float]:
    """(tau_roll, tau_pitch) [N m] driving roll and pitch to zero."""
    return (-gains.Kp_roll * phi - gains.Kd_roll * p,
            -gains.Kp_pitch * theta - gains.Kd_pitch * q)
