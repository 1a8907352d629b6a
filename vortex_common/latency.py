"""Bounded-memory timing records for nodes that run for hours: a streaming latency histogram
with quantiles of bounded relative error, and a ring of the latest (stamp, time) pairs (no ROS).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["LatencyHistogram", "StampRing"]


class LatencyHistogram:
    """Counts of durations in logarithmic bins: memory is fixed whatever the number of samples.

    Bins are ``ratio`` wide (1 % by default) from ``low`` to ``high``, so a quantile is known to
    within ``sqrt(ratio)``, 0.5 %; smaller and larger values go to an under- and an overflow
    bin (min and max are kept exactly). Units are the caller's (microseconds in the nodes).

    Parameters
    ----------
    low, high : float    range of the bins, 0 < low < high
    ratio : float        width of a bin, upper / lower edge, > 1
    """

    def __init__(self, low: float = 1.0, high: float = 1e8, ratio: float = 1.01) -> None:
        if not (0.0 < low < high and math.isfinite(high) and ratio > 1.0):
            raise ValueError(f"LatencyHistogram: need 0 < low < high and ratio > 1, got "
                             f"{low!r}, {high!r}, {ratio!r}")
        self._log_low = math.log(low)
        self._log_ratio = math.log(ratio)
        self._n_bins = int(math.ceil((math.log(high) - self._log_low) / self._log_ratio))
        self._counts = np.zeros(self._n_bins + 2, dtype=np.int64)   # [under, bins..., over]
        self._low, self._ratio = float(low), float(ratio)
        self.count = 0
        self.min = math.inf
        self.max = -math.inf

    def add(self, value: float) -> None:
        """Record one duration (NaN is ignored)."""
        if not value == value:
            return
        if value < self._low:
            k = 0
        else:
            k = min(int((math.log(value) - self._log_low) / self._log_ratio), self._n_bins) + 1
        self._counts[k] += 1
        self.count += 1
        if value < self.min:
            self.min = value
        if value > self.max:
            self.max = value

    def quantile(self, q: float) -> float:
        """The ``q`` quantile (0..1): the sample of rank ceil(q n) as the geometric centre of its
        bin, clamped to [min, max] (the smallest and largest exactly); NaN without samples."""
        if not 0.0 <= q <= 1.0:
            raise ValueError(f"quantile: q must be in [0, 1], got {q!r}")
        if self.count == 0:
            return math.nan
        # the sample of rank ceil(q n) (1-based), as the 'inverted_cdf' definition
        rank = max(1, math.ceil(q * self.count))
        if rank == 1:
            return self.min                   # the extremes are known exactly
        if rank == self.count:
            return self.max
        k = int(np.searchsorted(np.cumsum(self._counts), rank))
        if k == 0:
            centre = self.min
        elif k > self._n_bins:
            centre = self.max
        else:
            centre = self._low * self._ratio ** (k - 1 + 0.5)
        return min(max(centre, self.min), self.max)

    def summary(self) -> dict[str, float]:
        """n, median, p99 and max (the stats files' shape)."""
        return {"n": int(self.count), "median": self.quantile(0.5), "p99": self.quantile(0.99),
                "max": float(self.max) if self.count else math.nan}


class StampRing:
    """The latest ``capacity`` (stamp, time) pairs, in order, in two fixed arrays: what a node
    keeps to join its time stamps with another node's (the chain latency of vortex-sil)
    without growing over a long run."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"StampRing: capacity must be >= 1, got {capacity!r}")
        self._stamps = np.zeros(capacity, dtype=np.int64)
        self._times = np.zeros(capacity, dtype=np.int64)
        self._next = 0
        self.total = 0          # pairs ever added

    def add(self, stamp: int, t: int) -> None:
        i = self._next
        self._stamps[i] = stamp
        self._times[i] = t
        self._next = (i + 1) % self._stamps.size
        self.total += 1

    def __len__(self) -> int:
        return min(self.total, self._stamps.size)

    def pairs(self) -> list[tuple[int, int]]:
        """The kept pairs, oldest first."""
        n = len(self)
        order = (np.arange(n) + (self._next - n)) % self._stamps.size
        return list(zip(self._stamps[order].tolist(), self._times[order].tolist()))
