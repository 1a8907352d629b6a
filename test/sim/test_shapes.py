"""Shapes and distances (vortex_sim/shapes.py) against independent computations: a bounded
minimiser for the box, dense sampling for segments, closed forms for the hull, scipy's rotations
for the attitude."""
import math

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from vortex_common.config import ConfigError
from vortex_common.model import rotation_matrix as rotation
from vortex_common.model import rotations
from vortex_sim.shapes import (Box, Capsule, Hull, hull_track_distance, load_hull,
                               point_segment_distance, shape_distance, shapes_distance)

RNG = np.random.default_rng(7)


def test_rotation_is_zyx_of_4_4():
    for _ in range(20):
        phi, theta, psi = RNG.uniform(-1.2, 1.2, 3)
        ref = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()   # R_z R_y R_x
        np.testing.assert_allclose(rotation(phi, theta, psi), ref, atol=1e-12)
    eta = RNG.uniform(-1, 1, (5, 6))
    np.testing.assert_allclose(rotations(eta), [rotation(*e[3:]) for e in eta], atol=1e-14)


def test_point_segment_distance_against_dense_sampling():
    a, b = np.array([1.0, -2.0, 0.5]), np.array([3.0, 1.0, 2.0])
    s = np.linspace(0.0, 1.0, 200_001)[:, None]
    dense = a + s * (b - a)
    p = RNG.uniform(-4, 6, (50, 3))
    ref = np.array([np.linalg.norm(dense - q, axis=1).min() for q in p])
    np.testing.assert_allclose(point_segment_distance(p, a, b), ref, atol=1e-4)
    # a degenerate segment is a point
    np.testing.assert_allclose(point_segment_distance(p, a, a), np.linalg.norm(p - a, axis=1))


def test_capsule_is_the_swept_segment():
    c = Capsule(np.zeros(3), np.array([0.0, 0.0, 2.0]), 0.1)
    np.testing.assert_allclose(c.distance(np.array([[1.0, 0.0, 1.0], [0.0, 0.0, 3.0],
                                                    [0.05, 0.0, 1.0]])), [0.9, 0.9, 0.0])


def test_box_distance_against_a_bounded_minimiser():
    box = Box(np.array([2.0, -1.0, 3.0]), math.radians(35.0), np.array([0.6, 0.2, 0.4]))
    R = Rotation.from_euler("z", 35.0, degrees=True).as_matrix()
    for p in RNG.uniform(-1, 5, (40, 3)):
        res = minimize(lambda u: np.sum((box.center + R @ u - p) ** 2), np.zeros(3),
                       bounds=list(zip(-box.half, box.half)), method="L-BFGS-B",
                       options={"ftol": 1e-15, "gtol": 1e-12})
        np.testing.assert_allclose(box.distance(p[None, :])[0], math.sqrt(res.fun), atol=1e-6)
    assert box.distance(box.center[None, :])[0] == 0.0        # inside


def test_box_surface_points_lie_on_its_faces_and_cover_them():
    box = Box(np.array([0.0, 0.0, 1.0]), 0.3, np.array([0.5, 0.25, 0.1]))
    pts, r = box.surface_points(0.02)
    assert r == 0.0
    np.testing.assert_allclose(box.distance(pts), 0.0, atol=1e-12)
    q = (pts - box.center) @ Rotation.from_euler("z", 0.3).as_matrix()
    on_face = np.isclose(np.abs(q), box.half, atol=1e-12).any(axis=1)
    assert on_face.all()
    # every point of the top face is within spacing / sqrt 2 of a sample
    top = np.column_stack([RNG.uniform(-0.5, 0.5, 300), RNG.uniform(-0.25, 0.25, 300),
                           np.full(300, 0.1)])
    top_w = box.center + top @ Rotation.from_euler("z", 0.3).as_matrix().T
    gaps = np.array([np.linalg.norm(pts - t, axis=1).min() for t in top_w])
    assert gaps.max() <= 0.02 / math.sqrt(2) + 1e-12


def test_shapes_distance_of_known_configurations():
    a = (Box(np.zeros(3), 0.0, np.array([0.5, 0.5, 0.5])),)
    b = (Box(np.array([1.3, 0.2, 0.0]), 0.0, np.array([0.5, 0.5, 0.5])),)       # faces 0.3 apart
    assert shapes_distance(a, b) == pytest.approx(0.3, abs=1e-12)
    # two crossing capsules at right angles, axes 1 m apart, radii 0.1 and 0.2
    c1 = (Capsule(np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), 0.1),)
    c2 = (Capsule(np.array([0.0, -1.0, 1.0]), np.array([0.0, 1.0, 1.0]), 0.2),)
    assert shapes_distance(c1, c2) == pytest.approx(0.7, abs=1e-12)
    c3 = (Capsule(np.array([0.0, -1.0, 0.25]), np.array([0.0, 1.0, 0.25]), 0.2),)
    assert shapes_distance(c1, c3) == 0.0                                      # they overlap
    assert shapes_distance(a, (Box(np.zeros(3), 1.0, np.full(3, 0.1)),)) == 0.0   # inside


HULL = Hull(0.36, 0.16)


def test_hull_distance_closed_forms():
    eta = np.zeros(6)
    p = np.array([[0.0, 0.0, 1.0],        # above the centre: 1 - half the thickness
                  [2.0, 0.0, 0.0],        # in the plane: 2 - radius
                  [0.28 + 0.3, 0.0, 0.4],   # beyond the rim, off the plane
                  [0.1, 0.1, 0.0]])       # inside
    np.testing.assert_allclose(HULL.distance_to_points(eta, p),
                               [1.0 - 0.08, 2.0 - 0.36, math.hypot(0.3, 0.4) - 0.08, 0.0])


def test_hull_turns_with_the_vehicle():
    """A point 1 m forward of a vehicle pitched 90 deg (nose up) is on its rim axis."""
    for _ in range(20):
        eta = np.r_[RNG.uniform(-3, 3, 3), RNG.uniform(-0.8, 0.8, 3)]
        R = Rotation.from_euler("ZYX", eta[[5, 4, 3]]).as_matrix()
        q = RNG.uniform(-1, 1, 3)                         # a point in the body frame
        p = eta[:3] + R @ q
        rho = math.hypot(q[0], q[1])
        ref = max(math.hypot(max(rho - 0.28, 0.0), q[2]) - 0.08, 0.0)
        assert HULL.distance_to_points(eta, p[None, :])[0] == pytest.approx(ref, abs=1e-12)
        assert HULL.distance_along(eta[None, :], p[None, :])[0] == pytest.approx(ref, abs=1e-12)


def test_hull_track_distance_to_a_sphere_is_within_the_sampling_error():
    """The sampled hull against a sphere (a capsule of zero length), whose exact distance is the
    point distance less its radius."""
    etas = np.column_stack([RNG.uniform(-1, 1, (30, 3)), RNG.uniform(-0.5, 0.5, (30, 3))])
    c, r = np.array([0.3, 1.1, -0.2]), 0.3
    sphere = (Capsule(c, c, r),)
    exact = np.maximum(HULL.distance_along(etas, np.tile(c, (30, 1))) - r, 0.0)
    got = hull_track_distance(HULL, etas, sphere, spacing=0.02)
    assert np.all(got >= exact - 1e-12)
    assert np.all(got - exact <= 0.02 / math.sqrt(2))
    # and the union of shapes is the minimum of its parts
    two = sphere + (Box(np.array([5.0, 5.0, 5.0]), 0.0, np.full(3, 0.1)),)
    np.testing.assert_allclose(shape_distance(two, etas[:, :3]),
                               np.maximum(np.linalg.norm(etas[:, :3] - c, axis=1) - r, 0.0))


def test_hull_skeleton_covers_the_core_disc():
    sk = HULL.skeleton(0.02)
    assert np.all(np.hypot(sk[:, 0], sk[:, 1]) <= 0.28 + 1e-12) and np.all(sk[:, 2] == 0.0)
    a = RNG.uniform(0, 2 * math.pi, 500)
    rho = 0.28 * np.sqrt(RNG.uniform(0, 1, 500))
    probe = np.column_stack([rho * np.cos(a), rho * np.sin(a), np.zeros(500)])
    gaps = np.array([np.linalg.norm(sk - q, axis=1).min() for q in probe])
    assert gaps.max() <= 0.02 / math.sqrt(2)


def test_the_vehicle_hull_from_vehicle_yaml(tmp_path):
    h = load_hull()
    assert (h.radius, h.thickness) == (0.36, 0.16)          # thesis sec. 4.3.2
    assert "4.3" in h.source
    bad = tmp_path / "v.yaml"
    for text, words in (("{}", "missing field 'hull'"),
                        ("hull: {radius_m: 0.36, thickness_m: 0.16, mass: 1}", "unknown field 'mass'"),
                        ("hull: {radius_m: 0.1, thickness_m: 0.5}", "thickness_m: must be <= 2"),
                        ("hull: {radius_m: .nan, thickness_m: 0.1}", "radius_m: must be finite")):
        bad.write_text(text)
        with pytest.raises(ConfigError, match=words):
            load_hull(bad)
