"""The mission manager's map of perceived targets: detections fused over time into tracks (no ROS).

Each perception message of a class (a PoseArray: one pose per object seen) updates the tracks of
that class: a detection joins the nearest track within the class's association radius (running
mean of the position, circular mean of the yaw), or starts a new one. A track counts as
confirmed after ``confirm`` detections, so a single false positive does not become a target; an
unconfirmed track not seen again within ``forget_s`` is dropped.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

#: Association radius per class [m]: detections of one object closer than this are merged
#: (below half the spacing of two objects of the class on the course: gate posts 1.2 m apart).
ASSOCIATION_RADIUS_M = {"gate": 0.5, "path_marker": 0.8, "buoy": 0.6, "bin": 0.4,
                        "torpedo_board": 1.0, "octagon": 1.5}


@dataclass
class Track:
    """One perceived object: mean position [m], mean yaw [rad] (from the summed unit vectors),
    number of detections, first and last time seen [s]."""

    x: float
    y: float
    z: float
    c: float          # sum of cos(yaw)
    s: float          # sum of sin(yaw)
    count: int
    first_t: float
    last_t: float

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    @property
    def yaw(self) -> float:
        return math.atan2(self.s, self.c)

    def add(self, x: float, y: float, z: float, yaw: float, t: float) -> None:
        n = self.count + 1
        self.x += (x - self.x) / n
        self.y += (y - self.y) / n
        self.z += (z - self.z) / n
        self.c += math.cos(yaw)
        self.s += math.sin(yaw)
        self.count = n
        self.last_t = t


class TargetMap:
    """Tracks per object class, fed by :meth:`update` with each perception message."""

    def __init__(self, confirm: int = 3, forget_s: float = 5.0) -> None:
        self.confirm = int(confirm)
        self.forget_s = float(forget_s)
        self.tracks: dict[str, list[Track]] = {}

    def update(self, cls: str, detections: np.ndarray, t: float) -> bool:
        """Fuse the detections (n, 4) [x, y, z, yaw] of class ``cls`` seen at time ``t`` [s].
        Returns whether a track was confirmed by this update (worth persisting)."""
        tracks = self.tracks.setdefault(cls, [])
        radius = ASSOCIATION_RADIUS_M.get(cls, 0.5)
        confirmed = False
        used: set[int] = set()
        for x, y, z, yaw in np.asarray(detections, dtype=float).reshape(-1, 4).tolist():
            best, k_best = radius, -1
            for k, tr in enumerate(tracks):
                if k in used:
                    continue
                d = math.hypot(tr.x - x, tr.y - y)
                if d <= best:
                    best, k_best = d, k
            if k_best < 0:
                tracks.append(Track(x, y, z, math.cos(yaw), math.sin(yaw), 1, t, t))
                used.add(len(tracks) - 1)
                confirmed |= self.confirm == 1
            else:
                tr = tracks[k_best]
                tr.add(x, y, z, yaw, t)
                used.add(k_best)
                confirmed |= tr.count == self.confirm
        # unconfirmed tracks that were not seen again for a while were false positives
        tracks[:] = [tr for tr in tracks
                     if tr.count >= self.confirm or t - tr.last_t <= self.forget_s]
        return confirmed

    def confirmed(self, cls: str) -> list[Track]:
        """The confirmed tracks of ``cls``."""
        return [tr for tr in self.tracks.get(cls, []) if tr.count >= self.confirm]

    def last_seen(self, cls: str) -> float:
        """When a confirmed track of ``cls`` was last updated [s] (-inf if never)."""
        times = [tr.last_t for tr in self.confirmed(cls)]
        return max(times) if times else -math.inf

    def clear(self, cls: str) -> None:
        """Forget every track of ``cls`` (a retried task searches afresh)."""
        self.tracks.pop(cls, None)

    def to_dict(self) -> dict[str, Any]:
        return {cls: [asdict(tr) for tr in trs] for cls, trs in self.tracks.items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any], confirm: int, forget_s: float) -> "TargetMap":
        m = cls(confirm, forget_s)
        m.tracks = {k: [Track(**tr) for tr in v] for k, v in data.items()}
        return m
