"""Where things are relative to the vehicle: range and bearing off the surge axis, and the front
sector they fall in (the risk manager's danger zone, the front camera's view) (no ROS)."""
from __future__ import annotations


import numpy as np

from vortex_common.angles import wrap_to_pi


def range_bearing(eta: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """3-D range [m] and horizontal bearing off the surge axis [rad] (wrapped; positive to
    starboard) of ``points`` (k, >= 3) [x, y, z] from the vehicle at ``eta`` (6,)
    [x y z phi theta psi] (roll and pitch ignored: the vehicle is held level)."""
    pts = np.asarray(points, dtype=float)
    if pts.size == 0:
        return np.zeros(0), np.zeros(0)
    pts = np.atleast_2d(pts)
    d = pts[:, :3] - np.asarray(eta[:3], dtype=float)
    rng = np.sqrt((d * d).sum(axis=1))
    bearing = np.arctan2(d[:, 1], d[:, 0]) - float(eta[5])
    return rng, wrap_to_pi(bearing)


def in_front_sector(eta: np.ndarray, points: np.ndarray, range_m: float,
                    half_angle_rad: float) -> np.ndarray:
    """(k,) bool: which ``points`` are within ``range_m`` and within +-``half_angle_rad`` of the
    surge axis (the point at the vehicle itself counts as inside)."""
    rng, bearing = range_bearing(eta, points)
    return (rng <= range_m) & ((np.abs(bearing) <= half_angle_rad) | (rng < 1e-9))
