"""Thruster health at run time: the reports of several sources merged into the factors the
allocator uses (no ROS)."""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from .allocation import AllocationSettings, ThrustAllocator
from .failure_detector import DetectorParams, FailureDetector
from .vehicle import VehicleParams


class HealthError(ValueError):
    """A malformed health report (wrong length, a factor outside [0, 1], no source name)."""


def check_factors(factors: Sequence[float], m: int, what: str = "health") -> np.ndarray:
    """``factors`` as an (m,) array of numbers in [0, 1] (1 healthy, 0 failed, between:
    derated, its force bounds scaled by the factor); HealthError otherwise."""
    try:
        h = np.array(factors, dtype=float)
    except (TypeError, ValueError):
        raise HealthError(f"{what}: not a list of numbers") from None
    if h.shape != (m,):
        raise HealthError(f"{what}: expected {m} factors, got {h.size}")
    if not np.all(np.isfinite(h)) or np.any(h < 0.0) or np.any(h > 1.0):
        raise HealthError(f"{what}: factors must be in [0, 1], got {h.tolist()}")
    return h


class HealthBoard:
    """The latest report of each source (the simulator or the vehicle's own monitoring, the
    allocator's failure detector, an operator), merged: a thruster's factor is the smallest any
    source reports, so one source cannot clear what another has found; a source takes back its
    own report by reporting 1 again.

    Parameters
    ----------
    m : number of thrusters
    """

    def __init__(self, m: int) -> None:
        self.m = m
        self._reports: dict[str, np.ndarray] = {}
        self._merged = np.ones(m)

    def report(self, source: str, factors: Sequence[float]) -> bool:
        """Take ``source``'s full report; True if the merged factors changed."""
        if not source:
            raise HealthError("health: the report names no source")
        self._reports[source] = check_factors(factors, self.m)
        merged = np.min(np.vstack(list(self._reports.values())), axis=0)
        changed = not np.array_equal(merged, self._merged)
        self._merged = merged
        return changed

    @property
    def factors(self) -> np.ndarray:
        """(m,) merged health factors (1 for every thruster before any report)."""
        return self._merged.copy()

    def reports(self) -> dict[str, np.ndarray]:
        """The latest report of each source."""
        return {k: v.copy() for k, v in self._reports.items()}

    def describe(self) -> str:
        """``thruster 3 failed (simulator), thruster 1 at 50 % (thrust_allocator)`` or ``all
        healthy``."""
        parts = []
        for j, h in enumerate(self._merged):
            if h < 1.0:
                who = ", ".join(s for s, r in self._reports.items() if r[j] == h)
                parts.append(f"thruster {j} " + ("failed" if h == 0.0 else f"at {100 * h:.0f} %")
                             + f" ({who})")
        return ", ".join(parts) or "all healthy"


class FaultTolerantAllocator:
    """The allocator as the node and the in-process loop run it: health reports from any source
    reconfigure it at once (the next allocation uses them), and the failure detector, fed with
    the odometry and its own commands, reports what nobody else did.

    Parameters
    ----------
    base : the allocator of the healthy vehicle (weights, priorities)
    detector : a :class:`~vortex_control.failure_detector.FailureDetector`, or None
    source : the name the detector's reports go under
    """

    def __init__(self, base, detector=None, source: str = "thrust_allocator") -> None:
        self.base = base
        self.allocator = base
        self.detector = detector
        self.source = source
        self.board = HealthBoard(base.count)

    @classmethod
    def from_params(cls, p: Mapping[str, Any], vehicle: VehicleParams, *,
                    source: str = "thrust_allocator", time_constant: float | None = None,
                    saturate: bool = True) -> "FaultTolerantAllocator":
        """The allocator of the thrust allocator node's parameters ``p`` (its parameter table;
        config/tuning.yaml's thrust_allocator section): weights, priorities and, with
        ``failure_detection``, the detector (modelling the thrusters with ``time_constant``
        [s], default the vehicle's, and ``saturate``). The one place the node, the closed loop
        and the mission loop build it."""
        settings = AllocationSettings.from_values(p["dof_weights"], p.get("thruster_weights"),
                                                  p["priority"])
        detector = None
        if p["failure_detection"]:
            detector = FailureDetector(vehicle, detector_params(p), time_constant=time_constant,
                                       saturate=saturate)
        return cls(ThrustAllocator.from_settings(vehicle.thrusters, settings), detector,
                   source=source)

    @property
    def health(self) -> np.ndarray:
        """(m,) the merged health factors in use."""
        return self.board.factors

    def report(self, source: str, factors: Sequence[float]) -> bool:
        """A health report of ``source``; True if it changed what the allocator uses (it is
        then reconfigured before returning)."""
        changed = self.board.report(source, factors)
        if changed:
            self.allocator = self.base.with_health(self.board.factors)
        return changed

    def odometry(self, t: float, eta: np.ndarray, nu: np.ndarray) -> list[int]:
        """Feed the detector; the thrusters it newly found failed (already reported)."""
        if self.detector is None:
            return []
        new = self.detector.update(t, eta, nu)
        if new:
            self.report(self.source, self.detector.health())
        return new

    def attainable(self, tau: np.ndarray) -> np.ndarray:
        """(6,) the wrench the current allocation achieves for ``tau`` (a look ahead, as the
        lead filter's: the detector is not told, the command that follows tells it)."""
        return self.allocator.attainable(tau)

    def allocate(self, tau: np.ndarray):
        """:meth:`ThrustAllocator.allocate` with the current health; the detector is told."""
        result = self.allocator.allocate(tau)
        if self.detector is not None:
            self.detector.command(result.f, self.allocator.health)
        return result


def detector_params(p: Mapping[str, Any]) -> DetectorParams:
    """The failure detector's settings of the thrust allocator node's parameters ``p``."""
    return DetectorParams(threshold=p["detection_threshold"], confirm_s=p["detection_confirm_s"],
                          min_force=p["detection_min_force_N"],
                          velocity_noise=tuple(p["odometry_velocity_noise"]))
