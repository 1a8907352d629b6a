"""The risk manager (thesis sec. 5.2.2, Fig. 5.3): a dynamic obstacle closer than 2 m within
+-20 deg of the front camera's axis interrupts the mission (RiskHandling, RISK_DP); once the zone
has been clear for a while, NormalOperation again and the mission goes on (no ROS).

Beyond the thesis (``keep_clear_m``, 0 turns it off): an obstacle that leaves the zone sideways
is out of the front camera's view too, but it is still there. So the zone counts as clear only
when, in addition, every obstacle seen in the last ``memory_s``, carried on at the velocity
estimated from its detections, is farther than ``keep_clear_m`` from the vehicle; else the
vehicle would go on and pass the obstacle it has just let cross at a few decimetres.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import in_front_sector
from .statecharts import NORMAL, RISK, RISK_STATES, RISK_TRANSITIONS, build


class RiskError(ValueError):
    """Bad risk-manager parameters."""


@dataclass(frozen=True)
class RiskParams:
    """distance_m : the danger zone's radius [m] (thesis: 2 m); half_angle_deg : its half angle
    about the surge axis [deg] (20); clear_s : how long the zone must be clear before the mission
    goes on [s]; keep_clear_m : how far the obstacles seen, carried on at their velocity, must be
    before the mission goes on [m] (0: only the zone, as the thesis); memory_s : how long an
    obstacle out of view is carried on [s]."""

    distance_m: float = 2.0
    half_angle_deg: float = 20.0
    clear_s: float = 3.0
    keep_clear_m: float = 3.0
    memory_s: float = 15.0

    def __post_init__(self) -> None:
        for name, low in (("distance_m", 0.0), ("half_angle_deg", 0.0), ("clear_s", -1e-12),
                          ("keep_clear_m", -1e-12), ("memory_s", -1e-12)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > low):
                raise RiskError(f"{name}: must be a finite number > {max(low, 0.0):g}, got {v!r}")
        if self.half_angle_deg > 180.0:
            raise RiskError(f"half_angle_deg: must be <= 180, got {self.half_angle_deg}")


class _Model:
    pass


@dataclass
class _Track:
    """An obstacle seen: last position (2,) [m], velocity estimate (2,) [m/s], when [s]."""

    xy: np.ndarray
    v: np.ndarray
    t: float

    def at(self, t: float) -> np.ndarray:
        return self.xy + self.v * (t - self.t)


#: Detections of one obstacle in successive frames are closer than this [m].
_ASSOCIATION_M = 1.0


class RiskManager:
    """The Fig. 5.3 statechart driven by the obstacles perception reports.

    :meth:`step` takes the time [s], the vehicle's pose (6,) and the obstacles (k, >= 3)
    [x, y, z, ...] in odom; it returns whether the risk is being handled.
    """

    def __init__(self, params: RiskParams = RiskParams(), log=None) -> None:
        self.params = params
        self._half = math.radians(params.half_angle_deg)
        self._log = log or (lambda _line: None)
        self.model = _Model()
        build(self.model, list(RISK_STATES), list(RISK_TRANSITIONS), NORMAL)
        self._clear_since: float | None = None
        self.closest: float = math.inf       # closest obstacle in the zone at the last step [m]
        self.tracks: list[_Track] = []

    @property
    def state(self) -> str:
        return self.model.state

    @property
    def handling(self) -> bool:
        return self.state == RISK

    def in_zone(self, eta: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
        """(k,) bool: the obstacles inside the danger zone of the vehicle at ``eta``."""
        return in_front_sector(eta, obstacles, self.params.distance_m, self._half)

    def _track(self, t: float, obstacles: np.ndarray) -> None:
        """Update the tracks with the obstacles seen at ``t`` (nearest to each prediction)."""
        for x, y in obstacles[:, :2].tolist() if obstacles.size else []:
            p = np.array([x, y])
            best, k = _ASSOCIATION_M, -1
            for i, tr in enumerate(self.tracks):
                d = float(np.hypot(*(tr.at(t) - p)))
                if d < best:
                    best, k = d, i
            if k < 0:
                self.tracks.append(_Track(p, np.zeros(2), t))
                continue
            tr = self.tracks[k]
            if t > tr.t:
                v = (p - tr.xy) / (t - tr.t)
                tr.v = 0.7 * tr.v + 0.3 * v if np.any(tr.v) else v   # smoothed
            tr.xy, tr.t = p, t
        self.tracks = [tr for tr in self.tracks if t - tr.t <= self.params.memory_s]

    def predicted_clear(self, t: float, eta: np.ndarray) -> bool:
        """Whether every obstacle tracked, carried on to ``t``, is beyond keep_clear_m."""
        keep = self.params.keep_clear_m
        return keep <= 0.0 or all(float(np.hypot(*(tr.at(t) - eta[:2]))) > keep
                                  for tr in self.tracks)

    def step(self, t: float, eta: np.ndarray, obstacles: np.ndarray) -> bool:
        obstacles = np.asarray(obstacles, dtype=float)
        self._track(t, obstacles.reshape(-1, obstacles.shape[-1]) if obstacles.size else obstacles)
        inside = self.in_zone(eta, obstacles) if obstacles.size else np.zeros(0, dtype=bool)
        if inside.any():
            d = obstacles[inside, :3] - np.asarray(eta[:3], dtype=float)
            self.closest = float(np.sqrt((d * d).sum(axis=1)).min())
        else:
            self.closest = math.inf
        if self.state == NORMAL:
            if inside.any():
                self.model.obstacle_close()
                self._clear_since = None
                self._log(f"obstacle {self.closest:.2f} m ahead: risk handling (RISK_DP)")
        elif inside.any() or not self.predicted_clear(t, np.asarray(eta, dtype=float)):
            self._clear_since = None
        else:
            if self._clear_since is None:
                self._clear_since = t
            if t - self._clear_since >= self.params.clear_s:
                self.model.zone_clear()
                self._log(f"zone clear for {self.params.clear_s:g} s: normal operation")
        return self.handling
