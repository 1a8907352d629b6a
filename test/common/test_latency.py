"""vortex_common.latency: the bounded-memory timing records of the nodes, against numpy's
percentiles of the same samples (the oracle) and a plain list."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vortex_common.latency import LatencyHistogram, StampRing


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_histogram_quantiles_within_half_a_percent_of_numpy(seed):
    rng = np.random.default_rng(seed)
    x = np.concatenate([rng.lognormal(np.log(1200.0), 0.3, 20_000),     # a latency's bulk [us]
                        rng.uniform(3000.0, 300_000.0, 200)])            # and its stalls
    h = LatencyHistogram()
    for v in x:
        h.add(float(v))
    for q in (0.01, 0.5, 0.9, 0.99, 0.999):
        want = float(np.percentile(x, 100 * q, method="inverted_cdf"))
        assert abs(h.quantile(q) / want - 1.0) <= 0.005 + 1e-12, (q, h.quantile(q), want)
    s = h.summary()
    assert s["n"] == x.size and s["max"] == x.max() and h.min == x.min()
    assert h.quantile(0.0) == x.min() and h.quantile(1.0) == x.max()


def test_histogram_memory_is_fixed_and_edges_are_kept():
    h = LatencyHistogram(low=10.0, high=1000.0)
    size = h._counts.nbytes
    for v in (0.5, 5.0, 50.0, 5e4, math.nan):
        h.add(v)
    assert h._counts.nbytes == size and h.count == 4
    assert h.quantile(0.25) == 0.5 and h.quantile(1.0) == 5e4        # under/overflow: min/max
    assert math.isnan(LatencyHistogram().quantile(0.5))
    with pytest.raises(ValueError):
        LatencyHistogram(low=0.0)


def test_ring_keeps_the_latest_pairs_in_order():
    r = StampRing(4)
    ref = []
    for k in range(11):
        r.add(k, 100 + k)
        ref.append((k, 100 + k))
        assert r.pairs() == ref[-4:] and len(r) == min(k + 1, 4)
    assert r.total == 11
