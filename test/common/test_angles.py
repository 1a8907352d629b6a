"""vortex_common.angles against atan2(sin, cos) and the definition of the branch."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vortex_common.angles import nearest_branch, wrap_to_pi


@pytest.mark.parametrize("seed", range(3))
def test_wrap_matches_atan2_of_sin_and_cos(seed):
    a = np.random.default_rng(seed).uniform(-50.0, 50.0, 1000)
    w = wrap_to_pi(a)
    assert isinstance(w, np.ndarray) and w.shape == a.shape
    assert np.all((w >= -math.pi) & (w < math.pi))
    # the oracle is atan2 of the angle's sine and cosine: the same direction
    assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert_allclose(w, np.arctan2(np.sin(a), np.cos(a)), atol=1e-9)


def test_wrap_keeps_floats_floats_and_takes_pi_to_minus_pi():
    assert type(wrap_to_pi(1.0)) is float and type(wrap_to_pi(7)) is float
    assert wrap_to_pi(math.pi) == -math.pi
    assert wrap_to_pi(-math.pi) == -math.pi
    assert wrap_to_pi(0.25) == 0.25
    assert wrap_to_pi([0.0, 3 * math.pi]).tolist() == pytest.approx([0.0, -math.pi])


@pytest.mark.parametrize("ref", [-20.0, -math.pi, 0.0, 2.5, 40.0])
def test_nearest_branch_is_within_pi_of_the_reference_and_the_same_direction(ref):
    for a in np.linspace(-10.0, 10.0, 41):
        b = nearest_branch(float(a), ref)
        assert ref - math.pi - 1e-12 <= b < ref + math.pi + 1e-12
        assert math.remainder(b - a, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
