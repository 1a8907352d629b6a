"""The risk manager (thesis sec. 5.2.2, Fig. 5.3): a dynamic obstacle closer than 2 m within
+-20 deg of the front camera's axis interrupts the mission (RiskHandling, RISK_DP); once the zone
has been clear for a while, NormalOperation again and the mission goes on (no ROS).

It acts on the world model's confirmed obstacle tracks (:mod:`.world_model`), not on raw
detections: a false detection in one frame is never confirmed and does not stop the vehicle; a
real obstacle is confirmed after N of M frames (3 of 6 by default, 0.3 s at 10 Hz).

Beyond the thesis (``keep_clear_m``, 0 turns it off): an obstacle that leaves the zone sideways
is out of the front camera's view too, but it is still there. So the zone counts as clear only
when, in addition, every obstacle track of the last ``memory_s``, carried on at the velocity
its filter estimates, is farther than ``keep_clear_m`` from the vehicle; else the vehicle would
go on and pass the obstacle it has just let cross at a few decimetres.

An obstacle that stands still (a line fitted to its detections of the last seconds is slow:
a diver who stopped, an ROV parked at the end of its run) is not a risk to wait for: the mission's paths keep clear of
it as of any object (:meth:`.world_model.WorldModel.still`). Without that, a vehicle held for an
ROV parked in its way waited until its time ran out.

Also beyond the thesis (``blackout_s``, 0 turns it off): a risk manager that judged no frame for
that long (its process stopped, perception silent) knows nothing of what moved meanwhile; its
first frame after that starts a risk handling, left as any other (the zone clear, every
obstacle it sees again beyond ``keep_clear_m``). Without it, a vehicle held while the risk
manager was stopped went on past the obstacle that had crossed meanwhile at 0.32 m (SIL).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import in_front_sector
from .statecharts import NORMAL, RISK, RISK_STATES, RISK_TRANSITIONS, build
from .world_model import OBSTACLE, WorldModel, WorldModelParams


class RiskError(ValueError):
    """Bad risk-manager parameters."""


@dataclass(frozen=True)
class RiskParams:
    """distance_m : the danger zone's radius [m] (thesis: 2 m); half_angle_deg : its half angle
    about the surge axis [deg] (20); clear_s : how long the zone must be clear before the mission
    goes on [s]; keep_clear_m : how far the obstacles seen, carried on at their velocity, must be
    before the mission goes on [m] (0: only the zone, as the thesis); memory_s : how long an
    obstacle out of view is carried on [s]; blackout_s : no frame judged for this long starts a
    risk handling at the next [s] (0: never)."""

    distance_m: float = 2.0
    half_angle_deg: float = 20.0
    clear_s: float = 3.0
    keep_clear_m: float = 3.0
    memory_s: float = 15.0
    blackout_s: float = 2.0

    def __post_init__(self) -> None:
        for name, low in (("distance_m", 0.0), ("half_angle_deg", 0.0), ("clear_s", -1e-12),
                          ("keep_clear_m", -1e-12), ("memory_s", -1e-12),
                          ("blackout_s", -1e-12)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > low):
                raise RiskError(f"{name}: must be a finite number > {max(low, 0.0):g}, got {v!r}")
        if self.half_angle_deg > 180.0:
            raise RiskError(f"half_angle_deg: must be <= 180, got {self.half_angle_deg}")


class _Model:
    pass


class RiskManager:
    """The Fig. 5.3 statechart driven by the obstacles perception reports.

    :meth:`step` takes the time [s], the vehicle's pose (6,) and the obstacle frames received
    since the last step (each (k, 4) [x, y, z, yaw] in odom; a single array is one frame); it
    returns whether the risk is being handled. ``world`` sets the obstacle tracker's
    parameters (its camera zone should be perception's).
    """

    def __init__(self, params: RiskParams = RiskParams(), log=None,
                 world: WorldModelParams | None = None) -> None:
        self.params = params
        self._half = math.radians(params.half_angle_deg)
        self._log = log or (lambda _line: None)
        self.model = _Model()
        build(self.model, list(RISK_STATES), list(RISK_TRANSITIONS), NORMAL)
        self._clear_since: float | None = None
        self.closest: float = math.inf       # closest obstacle in the zone at the last step [m]
        self._last_t: float | None = None
        world = world or WorldModelParams()
        self.world = WorldModel(WorldModelParams(**{**world.__dict__,
                                                    "obstacle_memory_s": params.memory_s}),
                                classes=(OBSTACLE,))

    @property
    def tracks(self):
        """The confirmed obstacle tracks."""
        return self.world.confirmed(OBSTACLE)

    @property
    def state(self) -> str:
        return self.model.state

    @property
    def handling(self) -> bool:
        return self.state == RISK

    def in_zone(self, eta: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
        """(k,) bool: the obstacles inside the danger zone of the vehicle at ``eta``."""
        return in_front_sector(eta, obstacles, self.params.distance_m, self._half)

    def predicted_clear(self, t: float, eta: np.ndarray) -> bool:
        """Whether every obstacle tracked, carried on to ``t``, is beyond keep_clear_m."""
        keep = self.params.keep_clear_m
        return keep <= 0.0 or all(float(np.hypot(*(tr.at(t) - eta[:2]))) > keep
                                  for tr in self.tracks
                                  if t - tr.last_t <= self.params.memory_s
                                  and not self.world.still(tr))

    def step(self, t: float, eta: np.ndarray, obstacles) -> bool:
        eta = np.asarray(eta, dtype=float)
        frames = obstacles if isinstance(obstacles, (list, tuple)) else [obstacles]
        self.world.update(t, eta, {OBSTACLE: [np.asarray(f, dtype=float).reshape(-1, 4)
                                              if np.asarray(f).size else np.zeros((0, 4))
                                              for f in frames]})
        tracked = self.world.obstacles(t, moving=True)    # one that stands still is an object
        inside = self.in_zone(eta, tracked) if len(tracked) else np.zeros(0, dtype=bool)
        if inside.any():
            d = tracked[inside, :3] - eta[:3]
            self.closest = float(np.sqrt((d * d).sum(axis=1)).min())
        else:
            self.closest = math.inf
        gap = 0.0 if self._last_t is None else t - self._last_t
        self._last_t = t
        if self.state == NORMAL:
            if self.params.blackout_s > 0.0 and gap > self.params.blackout_s:
                self.model.obstacle_close()
                self._clear_since = None
                self._log(f"no frame judged for {gap:.1f} s: risk handling (RISK_DP) until the "
                          "zone is seen clear")
            elif inside.any():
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
