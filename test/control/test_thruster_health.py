"""vortex_control.thruster_health: reports of several sources merged (the smallest factor wins, a
source only takes back its own), and the allocator reconfigured before the next allocation."""
import numpy as np
import pytest
from numpy.testing import assert_allclose

from vortex_control.allocation import DEFAULT_PRIORITY, ThrustAllocator
from vortex_control.thruster_health import (FaultTolerantAllocator, HealthBoard, HealthError,
                                            check_factors)


def test_board_merges_sources_by_the_smallest_factor():
    b = HealthBoard(8)
    assert_allclose(b.factors, 1.0) and b.describe() == "all healthy"
    assert b.report("simulator", [1, 1, 1, 0, 1, 1, 1, 1])
    assert not b.report("simulator", [1, 1, 1, 0, 1, 1, 1, 1])          # no change
    assert b.report("thrust_allocator", [1, 0.5, 1, 1, 1, 1, 1, 0])
    assert_allclose(b.factors, [1, 0.5, 1, 0, 1, 1, 1, 0])
    assert b.describe() == ("thruster 1 at 50 % (thrust_allocator), thruster 3 failed "
                            "(simulator), thruster 7 failed (thrust_allocator)")
    # one source cannot clear what another found; it takes back its own
    assert b.report("operator", np.ones(8)) is False
    assert b.report("simulator", np.ones(8))
    assert_allclose(b.factors, [1, 0.5, 1, 1, 1, 1, 1, 0])
    assert set(b.reports()) == {"simulator", "thrust_allocator", "operator"}


@pytest.mark.parametrize("factors, match", [
    ([1.0] * 7, "expected 8 factors"), ([1, 1, 1, 2, 1, 1, 1, 1], r"in \[0, 1\]"),
    ([1, 1, 1, np.nan, 1, 1, 1, 1], r"in \[0, 1\]"), (["a"] * 8, "not a list of numbers"),
])
def test_bad_reports_are_refused(factors, match):
    with pytest.raises(HealthError, match=match):
        check_factors(factors, 8)
    with pytest.raises(HealthError, match="no source"):
        HealthBoard(8).report("", np.ones(8))
    assert issubclass(HealthError, ValueError)


def test_a_report_reconfigures_before_the_next_allocation(vehicle):
    base = ThrustAllocator.from_params(vehicle.thrusters, dof_weights="range",
                                       priority=DEFAULT_PRIORITY)
    fta = FaultTolerantAllocator(base)
    tau = np.array([40.0, -10.0, 20.0, 1.0, -0.5, 8.0])
    assert_allclose(fta.allocate(tau).f, base.allocate(tau).f, atol=0)
    health = np.array([1, 1, 1, 1, 0, 1, 0.5, 1.0])
    assert fta.report("simulator", health)
    r = fta.allocate(tau)                                   # the very next allocation
    assert r.f[4] == 0.0 and abs(r.f[6]) <= 0.5 * 34.8
    assert_allclose(r.f, base.with_health(health).allocate(tau).f, atol=0)
    assert_allclose(fta.health, health)
    assert fta.odometry(0.0, np.zeros(6), np.zeros(6)) == []      # no detector: nothing found
