"""The target map (vortex_supervisor/targets.py): fusing detections into tracks."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vortex_supervisor.targets import TargetMap


def test_detections_of_one_object_merge_and_confirm():
    m = TargetMap(confirm=3)
    rng = np.random.default_rng(1)
    true = np.array([[5.0, 1.0, 1.5, 0.3], [5.0, -0.5, 1.5, 0.3]])
    confirmed_at = []
    for k in range(20):
        det = true + np.c_[rng.normal(0, 0.05, (2, 3)), rng.normal(0, 0.05, (2, 1))]
        if m.update("gate", det, float(k)):
            confirmed_at.append(k)
    assert confirmed_at == [2]
    tr = sorted(m.confirmed("gate"), key=lambda t: t.y)
    assert len(tr) == 2 and all(t.count == 20 for t in tr)
    np.testing.assert_allclose([[t.x, t.y] for t in tr], [[5.0, -0.5], [5.0, 1.0]], atol=0.05)
    assert tr[0].yaw == pytest.approx(0.3, abs=0.05)
    assert m.last_seen("gate") == 19.0


def test_a_single_false_positive_is_forgotten():
    m = TargetMap(confirm=3, forget_s=2.0)
    m.update("buoy", np.array([[1.0, 1.0, 1.0, 0.0]]), 0.0)
    for k in range(1, 6):
        m.update("buoy", np.zeros((0, 4)), float(k))
    assert m.tracks["buoy"] == [] and m.confirmed("buoy") == []


def test_yaw_mean_across_pi_and_round_trip():
    m = TargetMap(confirm=1)
    for yaw in (math.pi - 0.1, -math.pi + 0.1):
        m.update("path_marker", np.array([[2.0, 2.0, 4.8, yaw]]), 0.0)
    assert abs(abs(m.confirmed("path_marker")[0].yaw) - math.pi) < 1e-9
    back = TargetMap.from_dict(m.to_dict(), 1, 5.0)
    assert back.confirmed("path_marker")[0].count == 2
    m.clear("path_marker")
    assert m.confirmed("path_marker") == []
