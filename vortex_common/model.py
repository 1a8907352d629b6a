"""The vehicle's kinematics and restoring forces of thesis ch. 4 (no ROS): R(Theta) (4.4),
T_Theta (4.5), J(eta) (4.3) and g(eta) (sec. 4.6), for the robot's code and the simulator alike.

Angles: Theta = [phi, theta, psi] [rad], zyx Euler angles of ``base_link`` (FRD) in ``odom``
(NED); ``eta`` (6,) [x, y, z, phi, theta, psi] [m, rad]; ``nu`` (6,) [u, v, w, p, q, r]
[m/s, rad/s] in the body frame.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np


def _rotation_entries(cf: Any, sf: Any, ct: Any, st: Any, cp: Any, sp: Any) -> tuple:
    """The entries of R(Theta) (4.4), row by row, from the cosines and sines of phi, theta and
    psi (floats, or arrays for many poses at once): the one place the matrix is written out."""
    return ((cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st),
            (sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf),
            (-st, ct * sf, ct * cf))


def rotation_z(psi: float) -> np.ndarray:
    """R(psi) (3.3a), the R_z of (4.4): (3, 3) rotation about the vertical (down) axis, of
    [u, v, r] into [x_dot, y_dot, psi_dot] (and of a yawed body's points into odom)."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_b^n(Theta_nb), eq. (4.4): body FRD -> NED, zyx convention R = Rz(psi) Ry(theta) Rx(phi).

    (The thesis writes R_x R_y R_z in (4.4) but prints the matrix of Rz Ry Rx, which is the
    standard zyx Euler rotation of Fossen 2011 eq. 2.18; the matrix is what is implemented.)
    """
    return np.array(_rotation_entries(math.cos(phi), math.sin(phi), math.cos(theta),
                                      math.sin(theta), math.cos(psi), math.sin(psi)))


def rotations(eta: np.ndarray) -> np.ndarray:
    """(N, 3, 3) R(Theta) of (4.4) for each pose of ``eta`` (N, 6)."""
    eta = np.atleast_2d(eta)
    rows = _rotation_entries(np.cos(eta[:, 3]), np.sin(eta[:, 3]), np.cos(eta[:, 4]),
                             np.sin(eta[:, 4]), np.cos(eta[:, 5]), np.sin(eta[:, 5]))
    R = np.empty((len(eta), 3, 3))
    for i, row in enumerate(rows):
        for j, entry in enumerate(row):
            R[:, i, j] = entry
    return R


def angular_transform(phi: float, theta: float) -> np.ndarray:
    """T_Theta(Theta_nb), eq. (4.5): body rates [p, q, r] -> Euler angle rates (singular at theta = ±90°)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct = math.cos(theta)
    tt = math.tan(theta)
    return np.array([
        [1.0, sf * tt, cf * tt],
        [0.0, cf, -sf],
        [0.0, sf / ct, cf / ct],
    ])


def J(eta: np.ndarray) -> np.ndarray:
    """J_Theta(eta), eq. (4.3): (6, 6) block-diagonal kinematic transform, eta_dot = J(eta) nu."""
    out = np.zeros((6, 6))
    out[:3, :3] = rotation_matrix(eta[3], eta[4], eta[5])
    out[3:, 3:] = angular_transform(eta[3], eta[4])
    return out


def kinematics_terms(c_phi: float, s_phi: float, c_th: float, s_th: float, c_psi: float,
                     s_psi: float, nu: list[float]) -> list[float]:
    """J(eta) nu (4.3)-(4.5) from the Euler angles' cosines and sines: 6 floats."""
    u, v, w, p, q, r = nu
    cf, sf, ct, st = c_phi, s_phi, c_th, s_th
    r0, r1, r2 = _rotation_entries(cf, sf, ct, st, c_psi, s_psi)
    return [
        r0[0] * u + r0[1] * v + r0[2] * w,
        r1[0] * u + r1[1] * v + r1[2] * w,
        r2[0] * u + r2[1] * v + r2[2] * w,
        p + (sf * q + cf * r) * st / ct,
        cf * q - sf * r,
        (sf * q + cf * r) / ct,
    ]


def restoring_terms(c_phi: float, s_phi: float, c_th: float, s_th: float,
                    coeffs: tuple[float, float, float, float]) -> list[float]:
    """g(eta) from the roll/pitch cosines and sines and (W - B, y_g W - y_b B, z_g W - z_b B,
    x_g W - x_b B): 6 floats."""
    wb, yw, zw, xw = coeffs
    cf, sf, ct, st = c_phi, s_phi, c_th, s_th
    return [
        wb * st,
        -wb * ct * sf,
        -wb * ct * cf,
        -yw * ct * cf + zw * ct * sf,
        zw * st + xw * ct * cf,
        -xw * ct * sf - yw * st,
    ]


def restoring_coefficients(W: float, B: float, r_g: np.ndarray, r_b: np.ndarray) -> tuple[float, float, float, float]:
    """(W - B, y_g W - y_b B, z_g W - z_b B, x_g W - x_b B): the constants of g(eta)."""
    xg, yg, zg = (float(a) for a in r_g)
    xb, yb, zb = (float(a) for a in r_b)
    return (W - B, yg * W - yb * B, zg * W - zb * B, xg * W - xb * B)


def restoring_terms_of(eta: np.ndarray, coeffs: tuple[float, float, float, float]) -> list[float]:
    """g(eta) (see :func:`restoring`) from precomputed :func:`restoring_coefficients`: 6 floats."""
    phi, theta = float(eta[3]), float(eta[4])
    return restoring_terms(math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), coeffs)


def kinematics(eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """eta_dot = J(eta) nu (4.9a) written out in scalars, without building the 6 x 6 J."""
    phi, theta, psi = (float(a) for a in eta[3:6])
    return np.array(kinematics_terms(math.cos(phi), math.sin(phi), math.cos(theta),
                                     math.sin(theta), math.cos(psi), math.sin(psi), nu.tolist()))


def restoring(eta: np.ndarray, W: float, B: float, r_g: np.ndarray, r_b: np.ndarray) -> np.ndarray:
    """g(eta): restoring forces and moments [N, N m] in the body frame (Fossen 2011 eq. 4.6).

    For W = B, r_g = 0 and r_b = [0, 0, -a] and small angles this is the thesis's
    g(eta) = G eta with G = diag(0, 0, 0, aW, aW, 0) (sec. 4.6); the full trigonometric form
    is kept so that larger roll and pitch angles are still physical.
    """
    phi, theta = float(eta[3]), float(eta[4])
    return np.array(restoring_terms(math.cos(phi), math.sin(phi), math.cos(theta),
                                    math.sin(theta), restoring_coefficients(W, B, r_g, r_b)))
