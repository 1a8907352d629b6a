"""Solid shapes of the world's objects and of the vehicle's hull, and the distances between them
(no ROS): what the world file's checks and the run summary's closest approach are computed from.

An object is a union of primitives, each exact and convex: a :class:`Capsule` (a segment swept
by a sphere: pipes, posts, a spherical obstacle when the segment is a point) and a
:class:`Box` (yawed about the vertical: panels, bins, path-marker sections). Every primitive
gives the exact Euclidean distance from points to its solid (0 inside). The hull is the
thesis's disc (sec. 4.3.2: an octagon of diameter 0.72 m, 0.16 m thick) with a rounded rim
(:class:`Hull`); its distance to a primitive is taken over a fine sampling of the hull's
skeleton, which bounds the error by half the sample spacing times sqrt 2.

Frames: ``odom`` NED [m] (x north, y east, z down), yaw from north towards east [rad]; the
hull's body frame ``base_link`` FRD at the centre of origin.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from vortex_common.config import ConfigError, as_float, config_path, load_yaml, require
from vortex_common.model import rotation_matrix, rotation_z, rotations


# ----------------------------------------------------------------------------- primitives
@dataclass(frozen=True)
class Capsule:
    """The segment a-b swept by a sphere of ``radius`` (a = b: a sphere).

    a, b : (3,) ndarray  end points of the axis in odom [m]; radius [m]
    """

    a: np.ndarray
    b: np.ndarray
    radius: float

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Distance [m] from points ``p`` (n, 3) to the solid (0 inside), (n,)."""
        return np.maximum(point_segment_distance(p, self.a, self.b) - self.radius, 0.0)

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        """(centre (3,), radius) of a sphere holding the capsule."""
        c = 0.5 * (self.a + self.b)
        return c, 0.5 * float(np.linalg.norm(self.b - self.a)) + self.radius

    def surface_points(self, spacing: float) -> tuple[np.ndarray, float]:
        """Points of the axis at most ``spacing`` apart, and the radius swept about them."""
        n = max(2, int(math.ceil(np.linalg.norm(self.b - self.a) / spacing)) + 1)
        s = np.linspace(0.0, 1.0, n)[:, None]
        return self.a + s * (self.b - self.a), self.radius

    def moved(self, R: np.ndarray, c: np.ndarray) -> "Capsule":
        """The capsule rotated by ``R`` about the point ``c``."""
        return Capsule(c + R @ (self.a - c), c + R @ (self.b - c), self.radius)


@dataclass(frozen=True)
class Box:
    """A solid box, yawed about the vertical: centre, yaw of its x axis [rad], half extents.

    center : (3,) ndarray [m]; yaw [rad]; half : (3,) ndarray half extents along its x, y, z [m]
    """

    center: np.ndarray
    yaw: float
    half: np.ndarray

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Distance [m] from points ``p`` (n, 3) to the solid (0 inside), (n,)."""
        q = (np.asarray(p, dtype=float) - self.center) @ rotation_z(self.yaw)   # rows: R^T (p - c)
        return np.linalg.norm(np.maximum(np.abs(q) - self.half, 0.0), axis=1)

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        return self.center, float(np.linalg.norm(self.half))

    def surface_points(self, spacing: float) -> tuple[np.ndarray, float]:
        """Points of the six faces on a grid at most ``spacing`` apart (radius 0)."""
        axes = [np.linspace(-h, h, max(2, int(math.ceil(2 * h / spacing)) + 1)) for h in self.half]
        faces = []
        for k in range(3):
            i, j = [m for m in range(3) if m != k]
            gi, gj = np.meshgrid(axes[i], axes[j], indexing="ij")
            for sign in (-1.0, 1.0):
                f = np.empty((gi.size, 3))
                f[:, i], f[:, j], f[:, k] = gi.ravel(), gj.ravel(), sign * self.half[k]
                faces.append(f)
        local = np.vstack(faces)
        return self.center + local @ rotation_z(self.yaw).T, 0.0

    def moved(self, R: np.ndarray, c: np.ndarray) -> "Box":
        """The box rotated by ``R`` (a rotation about the vertical) about the point ``c``."""
        dyaw = math.atan2(R[1, 0], R[0, 0])
        return Box(c + R @ (self.center - c), self.yaw + dyaw, self.half)


Primitive = Capsule | Box


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] from points ``p`` (n, 3) to the segment a-b, (n,)."""
    p = np.asarray(p, dtype=float)
    d = b - a
    dd = float(d @ d)
    if dd == 0.0:
        return np.linalg.norm(p - a, axis=1)
    s = np.clip((p - a) @ d / dd, 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * d), axis=1)


def shape_distance(shape: Sequence[Primitive], p: np.ndarray) -> np.ndarray:
    """Distance [m] from points ``p`` (n, 3) to a union of primitives, (n,)."""
    p = np.atleast_2d(np.asarray(p, dtype=float))
    out = np.full(len(p), np.inf)
    for prim in shape:
        np.minimum(out, prim.distance(p), out=out)
    return out


def bounding_sphere(shape: Sequence[Primitive]) -> tuple[np.ndarray, float]:
    """(centre (3,), radius) of a sphere holding every primitive of ``shape``."""
    spheres = [prim.bounding_sphere() for prim in shape]
    c = np.mean([s[0] for s in spheres], axis=0)
    return c, max(float(np.linalg.norm(sc - c)) + r for sc, r in spheres)


def shapes_distance(a: Sequence[Primitive], b: Sequence[Primitive], spacing: float = 0.02) -> float:
    """Distance [m] between two unions of primitives (0 when they touch or overlap).

    Taken from the surface samples of each against the exact distance to the other, both ways,
    so the error is below ``spacing`` (it is exact whenever the closest points are at sample
    points, e.g. between parallel faces).
    """
    best = math.inf
    for one, other in ((a, b), (b, a)):
        for prim in one:
            pts, r = prim.surface_points(spacing)
            best = min(best, max(float(shape_distance(other, pts).min()) - r, 0.0))
            if best == 0.0:
                return 0.0
    return best


# ----------------------------------------------------------------------------- the hull
@dataclass(frozen=True)
class Hull:
    """The vehicle's hull: a disc of ``radius`` and ``thickness`` in the body x-y plane, centred
    on the body origin, its rim rounded (the flat disc of radius ``radius - thickness/2`` swept
    by a sphere of radius ``thickness/2``).

    radius [m], thickness [m], source : where the numbers come from
    """

    radius: float
    thickness: float
    source: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius) and math.isfinite(self.thickness)
                and 0.0 < self.thickness <= 2.0 * self.radius):
            raise ConfigError(f"hull: need 0 < thickness <= 2 radius, got radius {self.radius}, "
                              f"thickness {self.thickness}")

    @property
    def sweep(self) -> float:
        """Radius of the sphere swept over the flat disc [m]."""
        return 0.5 * self.thickness

    @property
    def core_radius(self) -> float:
        """Radius of the flat disc at the core [m]."""
        return self.radius - self.sweep

    def skeleton(self, spacing: float = 0.02) -> np.ndarray:
        """Body-frame points (m, 3) of the flat core disc (a square grid and its rim), every
        point of the disc within ``spacing / sqrt 2`` of one of them."""
        R0 = self.core_radius
        g = np.arange(-R0, R0 + 1e-12, spacing)
        gx, gy = np.meshgrid(g, g, indexing="ij")
        inside = gx ** 2 + gy ** 2 <= R0 ** 2
        n_rim = max(8, int(math.ceil(2 * math.pi * R0 / spacing)))
        a = np.linspace(0.0, 2 * math.pi, n_rim, endpoint=False)
        pts = np.vstack([np.column_stack([gx[inside], gy[inside]]),
                         R0 * np.column_stack([np.cos(a), np.sin(a)])])
        return np.column_stack([pts, np.zeros(len(pts))])

    def distance_to_points(self, eta: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Exact distance [m] from points ``p`` (n, 3) in odom to the hull at pose ``eta`` (6,)
        (0 inside), (n,)."""
        q = (np.atleast_2d(p) - eta[:3]) @ rotation_matrix(*eta[3:6])        # rows: R^T (p - p_b)
        return self._body_distance(q)

    def distance_along(self, eta: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Exact distance [m] from point p[k] to the hull at pose eta[k]: eta (N, 6), p (N, 3)
        -> (N,) (0 inside)."""
        eta = np.atleast_2d(eta)
        q = np.einsum("nji,nj->ni", rotations(eta), np.atleast_2d(p) - eta[:, :3])
        return self._body_distance(q)

    def _body_distance(self, q: np.ndarray) -> np.ndarray:
        rho = np.hypot(q[:, 0], q[:, 1])
        return np.maximum(np.hypot(np.maximum(rho - self.core_radius, 0.0), q[:, 2])
                          - self.sweep, 0.0)


def load_hull(path: str | os.PathLike[str] = "vehicle.yaml") -> Hull:
    """The ``hull`` section of ``config/vehicle.yaml`` (radius_m, thickness_m, source)."""
    p = config_path(path)
    data = require(load_yaml(p), "hull", str(p))
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: hull: expected a mapping with radius_m and thickness_m")
    for key in data:
        if key not in ("radius_m", "thickness_m", "source"):
            raise ConfigError(f"{p}: hull: unknown field '{key}'")
    radius = as_float(require(data, "radius_m", f"{p}: hull"), f"{p}: hull.radius_m", low=0.0,
                      low_open=True)
    thickness = as_float(require(data, "thickness_m", f"{p}: hull"), f"{p}: hull.thickness_m",
                         low=0.0, low_open=True)
    if thickness > 2.0 * radius:
        raise ConfigError(f"{p}: hull.thickness_m: must be <= 2 radius_m")
    return Hull(radius, thickness, str(data.get("source", "")))


def hull_track_distance(hull: Hull, eta: np.ndarray, shape: Sequence[Primitive],
                        spacing: float = 0.02, chunk: int = 256) -> np.ndarray:
    """Distance [m] between the hull at each pose of ``eta`` (N, 6) and a union of primitives,
    (N,): the minimum over the hull's skeleton (:meth:`Hull.skeleton` at ``spacing``) of the
    exact distance to the shape, less the rim's radius. Error below ``spacing / sqrt 2``."""
    eta = np.atleast_2d(eta)
    sk = hull.skeleton(spacing)
    out = np.empty(len(eta))
    for start in range(0, len(eta), chunk):
        e = eta[start:start + chunk]
        # world points of the skeleton at each pose: p_b + R(Theta) q
        pts = e[:, None, :3] + np.einsum("nij,mj->nmi", rotations(e), sk)
        d = shape_distance(shape, pts.reshape(-1, 3)).reshape(len(e), len(sk)).min(axis=1)
        out[start:start + len(e)] = np.maximum(d - hull.sweep, 0.0)
    return out
