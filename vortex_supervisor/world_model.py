"""The world model: perception's detections fused into tracked objects in odom, and the pingers'
bearings into pinger estimates (no ROS).

Per object class (the six course classes and ``obstacle``) each camera frame's detections are
checked for plausibility (finite, inside the camera zone that could have made them, inside the
operating area, not a flood), associated with the class's tracks (global nearest neighbour:
Mahalanobis gate, then the optimal assignment of :func:`scipy.optimize.linear_sum_assignment`)
and fused by a Kalman filter:

- objects of the course stand still: state [x, y] (and z) with an isotropic covariance
  ``p I`` (with an isotropic measurement covariance ``r I`` it stays isotropic, so one number
  per track is the exact filter), a small random walk ``q`` for slow drift;
- ``obstacle`` moves: a constant-velocity filter per horizontal axis (state [pos, vel], white
  acceleration of spectral density ``q_accel``), shared covariance for x and y.

A track is confirmed by N of M: ``confirm_hits`` hits within its last ``confirm_window`` frames
in which it was expected (the object inside a camera's zone, with a margin) or detected; a
single false detection never becomes an object. A confirmed track is deleted when it was
expected for at least ``delete_frames`` frames and for ``delete_after_s`` since it was last
detected (an object the camera should see but does not); a tentative one when it can no longer
reach N of M, or after ``tentative_timeout_s`` unseen. Frames in which no class saw anything
(a perception dropout looks like that) count against confirmed tracks only after
``dropout_grace_s``; against tentative ones always.

Structure: the gate's posts belong to one gate (:meth:`WorldModel.gate_posts` picks the three
posts that best form a straight gate); the tracks of a class are kept apart (two buoys two
tracks) by the association radius (:data:`ASSOCIATION_RADIUS_M`) and the one-to-one assignment.

Pingers (:class:`PingerTracker`): each bearing carries its pinger's frequency and the time it
was heard; a task uses only bearings of the frequency it selected, heard after it selected it.
Bearings heard from places at least ``baseline_m`` apart are intersected (least squares of the
bearing lines) into a position estimate; before that the recent bearings' circular mean.
"""
from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass, field, fields
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from vortex_common.angles import wrap_to_pi
from vortex_common.cameras import load_cameras

from .geometry import range_bearing

#: The classes the world model tracks: the course's objects and the moving obstacles.
COURSE_CLASSES = ("gate", "path_marker", "buoy", "bin", "torpedo_board", "octagon")
OBSTACLE = "obstacle"
CLASSES = COURSE_CLASSES + (OBSTACLE,)

#: Association radius per class [m]: a detection farther than this from a track is not that
#: track's, whatever the covariance says (below half the spacing of two objects of the class on
#: the course: gate posts 1.2 m apart, buoys 2 m).
ASSOCIATION_RADIUS_M = {"gate": 0.6, "path_marker": 0.8, "buoy": 0.6, "bin": 0.4,
                        "torpedo_board": 1.0, "octagon": 1.5, OBSTACLE: 1.0}

#: ... growing with a detection's error up to this factor (:meth:`WorldModel._associate`).
ASSOCIATION_GROWTH = 1.5

#: Half the horizontal extent of an object of each class about its reference point [m]
#: (the hull's clearance is measured from this radius): a gate post is a 2 in pipe, a buoy face
#: 0.61 m wide (a three-sided buoy's prism has a circumradius of 0.61 / sqrt(3) = 0.35 m), the
#: torpedo board 1.22 m wide, a diver about 0.4 m.
OBJECT_RADIUS_M = {"gate": 0.05, "buoy": 0.36, "torpedo_board": 0.61, OBSTACLE: 0.4}
#: Classes that stand in the water column at the mission's depths (paths keep clear of them);
#: path markers and bins lie on the bottom, the octagon floats at the surface.
BLOCKING = ("gate", "buoy", "torpedo_board")
#: An obstacle track stands still (a diver who stopped, an ROV parked at the end of its run or
#: waiting for its start) when the speed of a straight line fitted to its detections of the last
#: STILL_WINDOW_S (spanning at least STILL_MIN_SPAN_S, STILL_MIN_DETECTIONS of them) fell below
#: STILL_MPS and stayed below STILL_MOVING_MPS for STILL_AFTER_S since: paths keep clear of it as
#: of any object, and the risk manager does not wait for it to go away [s], [s], [-], [m/s],
#: [m/s], [s]. A line fit, not the filter's speed: the magnitude of a noisy velocity estimate is
#: biased above zero, and under a camera's noise a still diver's stays above STILL_MPS for good
#: (the vehicle then waited for it until its time ran out); seconds of detections average the
#: noise out. The two speeds are a hysteresis (a still track's fit wanders about zero), the
#: moving one below the slowest obstacle's 0.15 m/s; a lap's turn looks slow through the window
#: for less than STILL_AFTER_S.
STILL_WINDOW_S = 8.0
STILL_MIN_SPAN_S = 6.0
STILL_MIN_DETECTIONS = 10
STILL_MPS = 0.06
STILL_MOVING_MPS = 0.10
STILL_AFTER_S = 5.0
#: ... with this much added to its radius: it may set off again [m].
STILL_MARGIN_M = 1.0
#: The same line's velocity counts as the track's direction of travel (``Track.line_v``) once
#: its detections span LINE_MIN_SPAN_S [s] (and STILL_MIN_DETECTIONS): a diver seen crossing
#: the view for a few seconds is seen no longer, and the direction it went matters for good
#: (:mod:`.lanes`). Under a camera's noise sigma at N detections over a span T the line's
#: speed errs by about sigma sqrt(12 / N) / T (0.28 m, 30 over 3 s: 0.06 m/s, a 0.25 m/s
#: diver's direction within about 15 deg).
LINE_MIN_SPAN_S = 3.0

#: Two tracks of a still object's class closer than this fraction of the association radius are
#: one object (:meth:`WorldModel._merge`).
MERGE_FRACTION = 0.6
#: ... or closer than this [m] (gate posts: at least 1.2 m apart, seen with errors that grow
#: with range: a post seen from 5 m split into two tracks 0.36 m apart).
MERGE_M = {"gate": 0.5}
#: ... or, for these classes, closer than this [m] and (nearly) never detected in one frame: a
#: camera frame shows an object once, so two tracks that take turns at its detections are one
#: object (a gate post's detections, seen from 3-5 m with errors of 0.3-0.5 m, feed two or
#: three tracks 0.5-0.9 m apart), while two objects in view are detected together in most
#: frames in which either is. Judged over the last TOGETHER_FRAMES hits of each, once both
#: have TOGETHER_MIN_HITS in the frames they share; together in at most TOGETHER_FRACTION of
#: the fewer.
TOGETHER_M = {"gate": 0.9}
TOGETHER_FRAMES = 30
TOGETHER_MIN_HITS = 8
TOGETHER_FRACTION = 0.1

#: The bottom camera sees only what lies at least this much deeper than the vehicle [m].
BOTTOM_CAMERA_MIN_DZ_M = 0.25

#: A gate's section is at least this wide [m] (RoboSub's small section is 40 % of 3.05 m).
GATE_MIN_SECTION_M = 0.9

#: Classes whose detections are assigned by likelihood (Mahalanobis distance plus ln |S|) rather
#: than Mahalanobis distance alone: the gate's posts, 1.2 m apart and seen with errors of a
#: good part of that (:meth:`WorldModel._associate`).
LIKELIHOOD_COST = ("gate",)

#: chi-square 99 % quantile with 2 degrees of freedom: the Mahalanobis gate.
CHI2_2_99 = 9.21


class WorldModelError(ValueError):
    """Bad world-model parameters or input."""


@dataclass(frozen=True)
class WorldModelParams:
    """Parameters of :class:`WorldModel`.

    confirm_hits, confirm_window : N of M confirmation [frames]
    obstacle_confirm_hits : N for the moving obstacles (their false detections cluster near
        the camera, where a frame's zone is small)
    obstacle_speed_mps : the standard deviation of a new obstacle's speed [m/s]
    delete_frames, delete_after_s : a confirmed track expected this many frames and this long
        since its last detection without being seen is deleted [frames], [s]
    tentative_timeout_s : an unconfirmed track unseen this long is dropped [s]
    dropout_grace_s : blank frames count as misses only after this long [s]
    position_sigma_m, position_sigma_per_m : standard deviation of a detection's position, per
        axis, at zero range [m] and its growth with the range it was seen from [m per m]: a
        camera's position error grows with range (detector figures: docs/perception.md,
        "Perception presets"), so a far detection weighs less and its association gate is
        wider
    q_static : random walk of a still object [m^2/s]
    q_accel : white acceleration of an obstacle [m^2/s^3]
    obstacle_memory_s : an obstacle out of view is carried on this long [s]
    front_range_m, front_half_angle_deg, bottom_radius_m : the camera zones (perception's)
    view_margin_m, view_margin_deg : an object counts as expected only this far inside a zone
    bottom_expect_deg : ... and, for the bottom camera, within this angle of straight down: a
        camera's detections thin out off its axis (under ``harsh`` perception an object 45 deg
        or more off the bottom camera's axis is missed in every frame), so an object seen
        obliquely is not one that should have been seen [deg]
    min_range_m : nor closer than this (a camera does not see what touches it) [m]; a
        front-camera detection of a course object closer than this is implausible: a track
        there is never expected, so N of M could not refute it (false detections drawn
        uniformly in range crowd there, where a frame's zone is small)
    plausible_margin_m, plausible_margin_deg : a detection farther outside every zone than
        this is implausible (the camera could not have made it)
    max_detections : a message with more detections of one class is refused whole
    max_tentative : tentative tracks kept per class (the oldest go first)
    area : (k, 2) polygon of the operating area in odom [m] (empty: no check); a detection
        outside it by more than ``plausible_margin_m`` is implausible
    """

    confirm_hits: int = 3
    confirm_window: int = 6
    obstacle_confirm_hits: int = 4
    obstacle_speed_mps: float = 0.5
    delete_frames: int = 15
    delete_after_s: float = 2.0
    tentative_timeout_s: float = 3.0
    dropout_grace_s: float = 3.0
    position_sigma_m: float = 0.1
    position_sigma_per_m: float = 0.06
    q_static: float = 1e-4
    q_accel: float = 0.05
    obstacle_memory_s: float = 15.0
    front_range_m: float = field(default_factory=lambda: load_cameras()["front_range_m"])
    front_half_angle_deg: float = field(
        default_factory=lambda: load_cameras()["front_half_angle_deg"])
    bottom_radius_m: float = field(default_factory=lambda: load_cameras()["bottom_radius_m"])
    view_margin_m: float = 0.4
    bottom_expect_deg: float = 30.0
    view_margin_deg: float = 3.0
    min_range_m: float = 0.6
    plausible_margin_m: float = 1.0
    plausible_margin_deg: float = 10.0
    max_detections: int = 16
    max_tentative: int = 32
    area: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        for name in ("confirm_hits", "confirm_window", "obstacle_confirm_hits",
                     "delete_frames", "max_detections", "max_tentative"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise WorldModelError(f"{name}: must be an integer >= 1, got {v!r}")
        for name in ("confirm_hits", "obstacle_confirm_hits"):
            if getattr(self, name) > self.confirm_window:
                raise WorldModelError(f"{name} ({getattr(self, name)}) must not exceed "
                                      f"confirm_window ({self.confirm_window})")
        for name in ("obstacle_speed_mps", "delete_after_s", "tentative_timeout_s", "dropout_grace_s",
                     "position_sigma_m", "position_sigma_per_m", "q_static", "q_accel", "obstacle_memory_s",
                     "front_range_m", "front_half_angle_deg", "bottom_radius_m", "view_margin_m", "bottom_expect_deg",
                     "view_margin_deg", "min_range_m", "plausible_margin_m",
                     "plausible_margin_deg"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0.0:
                raise WorldModelError(f"{name}: must be a finite number >= 0, got {v!r}")
        if self.position_sigma_m <= 0.0:
            raise WorldModelError("position_sigma_m: must be > 0")
        if self.area and (len(self.area) < 3 or any(len(p) != 2 for p in self.area)):
            raise WorldModelError("area: expected a polygon of at least 3 [x, y] corners")


# ----------------------------------------------------------------------------- tracks
@dataclass
class Track:
    """One tracked object.

    id; cls; mean (2,) [m] (obstacles: (4,) [x, vx, y, vy]... stored as pos/vel below);
    p : horizontal position variance [m^2] (still objects); P (2, 2) per-axis [pos, vel]
    covariance (obstacles); z [m]; c, s : sums of cos/sin of the detected yaws; hits : frames
    in which it was detected; hit_frames : the numbers of the last TOGETHER_FRAMES frames that
    detected it (:attr:`WorldModel.frames`); window : the last frames in which it was expected or detected
    (1 hit, 0 miss); expected_misses : frames expected since the last hit; first_t, last_t [s];
    confirmed; recent : an obstacle's detections of the last :data:`STILL_WINDOW_S`, [t, x, y]
    each; still_since : since when the line fitted to them has been slow (:data:`STILL_MPS`) [s]
    (None: it moves); line_v : that line's velocity [vx, vy] [m/s] (None: too few detections
    yet), the direction a lap's lane is drawn along (:mod:`.lanes`): seconds of detections
    give it within a few degrees where one filter estimate under a camera's noise can be tens
    of degrees off.
    """

    id: int
    cls: str
    x: float
    y: float
    z: float
    c: float
    s: float
    p: float
    first_t: float
    last_t: float
    t: float                              # time of the state (predicted to)
    vx: float = 0.0
    vy: float = 0.0
    P: list = field(default_factory=lambda: [[0.0, 0.0], [0.0, 0.0]])
    hits: int = 1
    hit_frames: list = field(default_factory=list)
    window: list = field(default_factory=list)
    expected_misses: int = 0
    confirmed: bool = False
    recent: list = field(default_factory=list)
    still_since: float | None = None
    line_v: list | None = None

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    @property
    def yaw(self) -> float:
        return math.atan2(self.s, self.c)

    @property
    def count(self) -> int:
        return self.hits

    @property
    def velocity(self) -> np.ndarray:
        return np.array([self.vx, self.vy])

    def at(self, t: float) -> np.ndarray:
        """(2,) the position carried on to ``t`` at the estimated velocity [m]."""
        return np.array([self.x + self.vx * (t - self.t), self.y + self.vy * (t - self.t)])

    def variance(self) -> float:
        """Horizontal position variance per axis [m^2]."""
        return self.P[0][0] if self.cls == OBSTACLE else self.p

    def covariance(self) -> np.ndarray:
        """(3, 3) position covariance [m^2] (x, y, z; z taken as the horizontal one)."""
        v = self.variance()
        return np.diag([v, v, v])

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["P"] = [list(map(float, r)) for r in self.P]
        d["window"] = [int(b) for b in self.window]
        return d


_TRACK_FIELDS = frozenset(f.name for f in fields(Track))


def taking_turns(a: Sequence[int], b: Sequence[int]) -> bool:
    """Whether two tracks detected in the frames ``a`` and ``b`` (their last hits' frame
    numbers) take turns at one object's detections: over the frames since both were being
    detected, each has at least TOGETHER_MIN_HITS hits and at most TOGETHER_FRACTION of the
    fewer are in one frame."""
    if not a or not b:
        return False
    since = max(min(a), min(b))
    sa = {f for f in a if f >= since}
    sb = {f for f in b if f >= since}
    fewer = min(len(sa), len(sb))
    return fewer >= TOGETHER_MIN_HITS and len(sa & sb) <= TOGETHER_FRACTION * fewer


def _edges(poly: np.ndarray) -> tuple[np.ndarray, ...]:
    """The polygon's (k, 2) edges as rows (1, k): x1, y1 (each vertex), y2 (the next one's,
    the last back to the first's) and x2 - x1, y2 - y1."""
    nxt = np.roll(poly, -1, axis=0)
    return (poly[None, :, 0], poly[None, :, 1], nxt[None, :, 1],
            (nxt[:, 0] - poly[:, 0])[None, :], (nxt[:, 1] - poly[:, 1])[None, :])


def _in_polygon(xy: np.ndarray, poly: np.ndarray | tuple[np.ndarray, ...]) -> np.ndarray:
    """(n,) bool: points (n, 2) inside the polygon (k, 2), or of its :func:`_edges` (even-odd
    rule: the parity of the edges a ray to +x crosses, every point and edge at once)."""
    x1, y1, y2, dx, dy = _edges(poly) if isinstance(poly, np.ndarray) else poly
    x, y = xy[:, 0:1], xy[:, 1:2]
    crosses = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x1 + (y - y1) * dx / dy
    return np.logical_xor.reduce(crosses & (x < xc), axis=1)


def _distance_to_polygon(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(n,) distance of points (n, 2) to the polygon's boundary [m]."""
    best = np.full(len(xy), np.inf)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        ab = b - a
        u = np.clip(((xy - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        best = np.minimum(best, np.hypot(*(xy - (a + u[:, None] * ab)).T))
    return best


class WorldModel:
    """Tracks of every class, fed frame by frame; see the module docstring.

    Parameters
    ----------
    params : WorldModelParams
    confirm : overrides ``params.confirm_hits`` (the mission file's ``confirm_detections``)
    classes : the classes to track (default: all)
    """

    def __init__(self, params: WorldModelParams = WorldModelParams(), confirm: int | None = None,
                 classes: Sequence[str] = CLASSES) -> None:
        if confirm is not None and confirm != params.confirm_hits:
            params = WorldModelParams(**{**params.__dict__, "confirm_hits": int(confirm),
                                         "confirm_window": max(params.confirm_window,
                                                               int(confirm))})
        self.params = params
        self.classes = tuple(classes)
        self.tracks: dict[str, list[Track]] = {c: [] for c in self.classes}
        self.rejected: dict[str, int] = {}
        self.frames = 0
        self.next_id = 1
        self._blank_since: float | None = None
        self._area = np.asarray(params.area, dtype=float).reshape(-1, 2)
        self._area_edges = _edges(self._area)
        self._half = math.radians(params.front_half_angle_deg)

    # ------------------------------------------------------------------ zones
    def expected(self, eta: np.ndarray, pts: np.ndarray, cls: str) -> np.ndarray:
        """(n,) bool: which points (n, >= 3) a camera should see from ``eta`` (6,), with the
        margins (the front camera only for obstacles)."""
        pr = self.params
        if not len(pts):
            return np.zeros(0, dtype=bool)
        rng, bearing = range_bearing(eta, pts)
        front = (rng <= pr.front_range_m - pr.view_margin_m) & (rng >= pr.min_range_m) & (
            np.abs(bearing) <= self._half - math.radians(pr.view_margin_deg))
        if cls == OBSTACLE:
            return front
        d = np.asarray(pts, dtype=float)[:, :3] - np.asarray(eta[:3], dtype=float)
        h = np.hypot(d[:, 0], d[:, 1])
        bottom = (d[:, 2] > pr.view_margin_m) & (h <= pr.bottom_radius_m - pr.view_margin_m) & (
            np.arctan2(h, d[:, 2]) <= math.radians(pr.bottom_expect_deg))
        return front | bottom

    def plausible(self, eta: np.ndarray, det: np.ndarray, cls: str) -> tuple[np.ndarray, str]:
        """(n,) bool: which detections (n, 4) a camera at ``eta`` could have made, and the
        reason of the first refused one ("" if none)."""
        pr = self.params
        ok = np.all(np.isfinite(det), axis=1)
        why = "" if ok.all() else "not finite"
        safe = np.where(ok[:, None], det, 0.0)
        rng, bearing = range_bearing(eta, safe)
        front = (rng <= pr.front_range_m + pr.plausible_margin_m) & (
            np.abs(bearing) <= self._half + math.radians(pr.plausible_margin_deg))
        if cls != OBSTACLE:
            front &= rng >= pr.min_range_m
            d = safe[:, :3] - np.asarray(eta[:3], dtype=float)
            front |= (d[:, 2] > BOTTOM_CAMERA_MIN_DZ_M) & (
                np.hypot(d[:, 0], d[:, 1]) <= pr.bottom_radius_m + pr.plausible_margin_m)
        if not why and not (front | ~ok).all():
            why = "outside the camera's zone"
        ok &= front
        if len(self._area) and ok.any():
            inside = _in_polygon(safe[:, :2], self._area_edges)
            if not inside.all():
                out = ~inside
                inside[out] = _distance_to_polygon(safe[out, :2], self._area) \
                    <= pr.plausible_margin_m
            if not why and not (inside | ~ok).all():
                why = "outside the operating area"
            ok &= inside
        return ok, why

    def _reject(self, why: str, n: int = 1) -> None:
        self.rejected[why] = self.rejected.get(why, 0) + n

    # ------------------------------------------------------------------ the update
    def update(self, t: float, eta: np.ndarray, frames: Mapping[str, Sequence[np.ndarray]]
               ) -> bool:
        """Fuse one tick's frames: per class the list of messages (each (n, 4) [x, y, z, yaw]
        in odom; an empty array is a frame that saw nothing of the class) received since the
        last tick, seen from ``eta`` (6,) at ``t`` [s]. Returns whether a track was confirmed or
        deleted (worth persisting)."""
        eta = np.asarray(eta, dtype=float)
        changed = False
        blank = bool(frames) and all(
            all(np.asarray(m).size == 0 for m in msgs) for msgs in frames.values())
        if blank:
            if self._blank_since is None:
                self._blank_since = t
        else:
            self._blank_since = None
        count_misses = not blank or (t - self._blank_since >= self.params.dropout_grace_s)
        for cls, msgs in frames.items():
            if cls not in self.tracks:
                continue
            for det in msgs:
                changed |= self._frame(cls, t, eta, det, count_misses)
        return changed

    def _frame(self, cls: str, t: float, eta: np.ndarray, det: Any, count_misses: bool) -> bool:
        pr = self.params
        self.frames += 1
        det = np.asarray(det, dtype=float)
        if det.size and (det.ndim != 2 or det.shape[1] != 4):
            self._reject(f"{cls}: not (n, 4) detections")
            return False
        det = det.reshape(-1, 4)
        if len(det) > pr.max_detections:
            self._reject(f"{cls}: more than {pr.max_detections} detections in one message",
                         len(det))
            return False
        if len(det):
            ok, why = self.plausible(eta, det, cls)
            if not ok.all():
                self._reject(f"{cls}: {why}", int((~ok).sum()))
                det = det[ok]
        tracks = self.tracks[cls]
        for tr in tracks:
            self._predict(tr, t)
        R = self.noise(eta, det)
        assigned = self._associate(cls, tracks, det, R)
        changed = False
        hit_tracks = set()
        for i, k in assigned:
            tr = tracks[k]
            self._correct(tr, det[i], t, R[i])
            tr.hit_frames = tr.hit_frames[-(TOGETHER_FRAMES - 1):] + [self.frames]
            hit_tracks.add(k)
        new_ids = set()
        for i in sorted(set(range(len(det))) - {i for i, _ in assigned}):
            tr = self._new_track(cls, det[i], t, R[i])
            tracks.append(tr)
            new_ids.add(tr.id)
        # the expected ones that were not seen
        if tracks:
            pts = np.array([[tr.x, tr.y, tr.z] for tr in tracks])
            exp = self.expected(eta, pts, cls)
            for k, tr in enumerate(tracks):
                if tr.id in new_ids:
                    continue
                if k in hit_tracks:
                    tr.window.append(1)
                    tr.expected_misses = 0
                elif exp[k] and (count_misses or not tr.confirmed):
                    # (a tentative track must prove itself: a blank frame counts against it)
                    tr.window.append(0)
                    tr.expected_misses += 1
                else:
                    continue
                del tr.window[:-pr.confirm_window]
                if not tr.confirmed and sum(tr.window) >= self._n(cls):
                    tr.confirmed = True
                    changed = True
        keep: list[Track] = []
        for tr in tracks:
            if self._dead(tr, t):
                changed |= tr.confirmed
            else:
                keep.append(tr)
        keep = self._merge(cls, keep)
        tentative = [tr for tr in keep if not tr.confirmed]
        if len(tentative) > pr.max_tentative:
            drop = {tr.id for tr in sorted(tentative, key=lambda q: q.last_t)[
                :len(tentative) - pr.max_tentative]}
            keep = [tr for tr in keep if tr.id not in drop]
        self.tracks[cls] = keep
        return changed

    def _merge(self, cls: str, tracks: list[Track]) -> list[Track]:
        """Tracks of one still object that split (a detection outside the gate started a second
        track, and the one-to-one assignment kept both alive) merged back into the one with more
        detections: closer than ``MERGE_FRACTION`` of the association radius."""
        if cls == OBSTACLE or len(tracks) < 2:
            return tracks
        limit = MERGE_M.get(cls, MERGE_FRACTION * ASSOCIATION_RADIUS_M.get(cls, 0.5))
        apart = TOGETHER_M.get(cls, 0.0)
        tracks = sorted(tracks, key=lambda tr: -tr.hits)
        out: list[Track] = []
        for tr in tracks:
            for big in out:
                d = math.hypot(tr.x - big.x, tr.y - big.y)
                if d < limit or (d < apart and taking_turns(tr.hit_frames, big.hit_frames)):
                    # information-weighted mean of the two estimates
                    w1, w2 = 1.0 / big.p, 1.0 / tr.p
                    big.x = (w1 * big.x + w2 * tr.x) / (w1 + w2)
                    big.y = (w1 * big.y + w2 * tr.y) / (w1 + w2)
                    big.p = 1.0 / (w1 + w2)
                    big.c += tr.c
                    big.s += tr.s
                    big.hits += tr.hits
                    big.hit_frames = sorted(set(big.hit_frames) | set(tr.hit_frames))[
                        -TOGETHER_FRAMES:]
                    big.last_t = max(big.last_t, tr.last_t)
                    big.confirmed |= tr.confirmed
                    break
            else:
                out.append(tr)
        return out

    def _dead(self, tr: Track, t: float) -> bool:
        pr = self.params
        if tr.confirmed:
            if tr.expected_misses >= pr.delete_frames and t - tr.last_t >= pr.delete_after_s:
                return True
            return tr.cls == OBSTACLE and t - tr.last_t > pr.obstacle_memory_s
        if t - tr.last_t > pr.tentative_timeout_s:
            return True
        # had its M expected frames and did not reach N hits in them
        return len(tr.window) >= pr.confirm_window and sum(tr.window) < self._n(tr.cls)

    def _n(self, cls: str) -> int:
        """N of the N-of-M confirmation of ``cls``."""
        return self.params.obstacle_confirm_hits if cls == OBSTACLE else self.params.confirm_hits

    def noise(self, eta: np.ndarray, det: np.ndarray) -> np.ndarray:
        """(n,) the position variance per axis [m^2] of each detection (n, >= 3) seen from
        ``eta``: (position_sigma_m + position_sigma_per_m * range)^2."""
        det = np.asarray(det, dtype=float)
        if not det.size:
            return np.zeros(0)
        rng = np.linalg.norm(det.reshape(len(det), -1)[:, :3] - np.asarray(eta, dtype=float)[:3],
                             axis=1)
        return (self.params.position_sigma_m + self.params.position_sigma_per_m * rng) ** 2

    def _new_track(self, cls: str, d: np.ndarray, t: float, r: float | None = None) -> Track:
        r = self.params.position_sigma_m ** 2 if r is None else float(r)
        tr = Track(id=self.next_id, cls=cls, x=float(d[0]), y=float(d[1]), z=float(d[2]),
                   c=math.cos(d[3]), s=math.sin(d[3]), p=r, first_t=t, last_t=t, t=t,
                   window=[1])
        if cls == OBSTACLE:
            tr.P = [[r, 0.0], [0.0, self.params.obstacle_speed_mps ** 2]]   # speed unknown
        tr.confirmed = self._n(cls) <= 1
        self.next_id += 1
        return tr

    def _predict(self, tr: Track, t: float) -> None:
        dt = t - tr.t
        if dt <= 0.0:
            return
        if tr.cls == OBSTACLE:
            # constant velocity, white acceleration q: Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]
            F = np.array([[1.0, dt], [0.0, 1.0]])
            q = self.params.q_accel
            Q = q * np.array([[dt ** 3 / 3.0, dt ** 2 / 2.0], [dt ** 2 / 2.0, dt]])
            P = F @ np.array(tr.P) @ F.T + Q
            tr.x += tr.vx * dt
            tr.y += tr.vy * dt
            tr.P = P.tolist()
        else:
            tr.p += self.params.q_static * dt
        tr.t = t

    def _correct(self, tr: Track, d: np.ndarray, t: float, r: float | None = None) -> None:
        r = self.params.position_sigma_m ** 2 if r is None else float(r)
        if tr.cls == OBSTACLE:
            P = np.array(tr.P)
            S = P[0, 0] + r
            K = P[:, 0] / S                          # (2,) gain of [pos, vel]
            ex, ey = float(d[0]) - tr.x, float(d[1]) - tr.y
            tr.x += K[0] * ex
            tr.vx += K[1] * ex
            tr.y += K[0] * ey
            tr.vy += K[1] * ey
            tr.P = (P - np.outer(K, P[0, :])).tolist()
            self._judge_still(tr, t, float(d[0]), float(d[1]))
        else:
            k = tr.p / (tr.p + r)
            tr.x += k * (float(d[0]) - tr.x)
            tr.y += k * (float(d[1]) - tr.y)
            tr.p = (1.0 - k) * tr.p
        tr.z += (float(d[2]) - tr.z) / (tr.hits + 1)
        tr.c += math.cos(d[3])
        tr.s += math.sin(d[3])
        tr.hits += 1
        tr.last_t = t

    def _associate(self, cls: str, tracks: list[Track], det: np.ndarray,
                   R: np.ndarray | None = None) -> list[tuple[int, int]]:
        """[(detection, track)]: the optimal one-to-one assignment of the detections to the
        tracks within the Mahalanobis gate and the class's association radius (wider for a
        detection seen from far, up to ASSOCIATION_GROWTH times: two sigma of its error)."""
        if not len(det) or not tracks:
            return []
        if R is None:
            R = np.full(len(det), self.params.position_sigma_m ** 2)
        pos = np.array([[tr.x, tr.y] for tr in tracks])
        S = np.array([tr.variance() for tr in tracks])[None, :] + np.asarray(R)[:, None]
        diff = det[:, None, :2] - pos[None, :, :]
        d2 = (diff ** 2).sum(axis=2)
        m2 = d2 / S
        base = ASSOCIATION_RADIUS_M.get(cls, 0.5)
        radius = np.clip(2.0 * np.sqrt(np.asarray(R)), base, ASSOCIATION_GROWTH * base)
        ok = (m2 <= CHI2_2_99) & (d2 <= radius[:, None] ** 2)
        if not ok.any():
            return []
        big = 1e9
        # the negative log-likelihood of the pairing (up to a constant): without the ln |S| term
        # the Mahalanobis distance favours the least certain track, so that a post's detections
        # feed a track that split off it as readily as the post's own
        cost = np.where(ok, m2 + 2.0 * np.log(S) if cls in LIKELIHOOD_COST else m2, big)
        rows, cols = linear_sum_assignment(cost)
        return [(int(i), int(k)) for i, k in zip(rows, cols) if ok[i, k]]

    # ------------------------------------------------------------------ queries
    def in_dropout(self, t: float) -> bool:
        """Whether the frames up to ``t`` [s] have been blank (no class saw anything) for less
        than ``dropout_grace_s``: a perception dropout, whose frames are not misses."""
        return self._blank_since is not None and t - self._blank_since < \
            self.params.dropout_grace_s

    def confirmed(self, cls: str) -> list[Track]:
        """The confirmed tracks of ``cls``, most detected first."""
        return sorted((tr for tr in self.tracks.get(cls, []) if tr.confirmed),
                      key=lambda tr: -tr.hits)

    def last_seen(self, cls: str) -> float:
        """When a confirmed track of ``cls`` was last detected [s] (-inf if never)."""
        times = [tr.last_t for tr in self.confirmed(cls)]
        return max(times) if times else -math.inf

    def clear(self, cls: str) -> None:
        """Forget every track of ``cls`` (a retried task searches afresh)."""
        if cls in self.tracks:
            self.tracks[cls] = []

    def gate_posts(self, min_span_m: float = 2.0, max_span_m: float = 6.0) -> list[Track]:
        """The three confirmed gate posts that best form one gate: nearly on a line, spanning
        ``min_span_m`` .. ``max_span_m``, each section at least GATE_MIN_SECTION_M wide (no
        two tracks of one post); of such triples the one
        with the smallest off-line residual per detection weight. Fewer than three (or no such
        triple): the confirmed posts as they are."""
        posts = self.confirmed("gate")[:8]
        if len(posts) < 3:
            return posts
        best, best_cost = None, math.inf
        for tri in itertools.combinations(posts, 3):
            p = np.array([tr.xy for tr in tri])
            c = p.mean(axis=0)
            _, sv, vt = np.linalg.svd(p - c)
            proj = np.sort((p - c) @ vt[0])
            span = float(proj[-1] - proj[0])
            if not (min_span_m <= span <= max_span_m) or np.min(np.diff(proj)) < max(
                    0.2 * span, GATE_MIN_SECTION_M):
                continue                 # not a gate: two tracks of one post, or off the line
            cost = float(sv[1]) / math.sqrt(sum(tr.hits for tr in tri))
            if cost < best_cost:
                best, best_cost = list(tri), cost
        if best is not None:
            return best
        # no three posts form a gate yet: the posts that are apart (at most two), so that the
        # search goes on looking for the third
        apart: list[Track] = []
        for tr in posts:
            if all(math.hypot(tr.x - q.x, tr.y - q.y) >= 0.2 * min_span_m for q in apart):
                apart.append(tr)
        return apart[:2]

    @staticmethod
    def _judge_still(tr: Track, t: float, x: float, y: float) -> None:
        """Add the detection (x, y) at ``t`` to the obstacle track's recent ones and update
        ``line_v`` (:data:`LINE_MIN_SPAN_S`) and ``still_since`` (:data:`STILL_MPS`) from the
        least-squares line through them."""
        tr.recent.append([t, x, y])
        while tr.recent[0][0] < t - STILL_WINDOW_S:
            tr.recent.pop(0)
        span = t - tr.recent[0][0]
        if len(tr.recent) < STILL_MIN_DETECTIONS or span < LINE_MIN_SPAN_S:
            tr.still_since = tr.line_v = None
            return
        a = np.array(tr.recent)
        dt = a[:, 0] - a[:, 0].mean()
        slope = dt @ (a[:, 1:] - a[:, 1:].mean(axis=0)) / float(dt @ dt)   # (2,) [m/s]
        tr.line_v = [float(slope[0]), float(slope[1])]
        if span < STILL_MIN_SPAN_S:
            tr.still_since = None
            return
        speed = math.hypot(*tr.line_v)
        if tr.still_since is None:
            if speed < STILL_MPS:
                tr.still_since = t
        elif speed >= STILL_MOVING_MPS:
            tr.still_since = None

    @staticmethod
    def still(tr: Track) -> bool:
        """Whether the obstacle track ``tr`` stands still (:data:`STILL_MPS`)."""
        return tr.still_since is not None and tr.last_t - tr.still_since >= STILL_AFTER_S

    def obstacles(self, t: float, moving: bool = False) -> np.ndarray:
        """(k, 4) [x, y, z, speed heading] of the confirmed obstacles carried on to ``t``
        (``moving``: only those that do not stand still)."""
        rows = []
        for tr in self.confirmed(OBSTACLE):
            if moving and self.still(tr):
                continue
            p = tr.at(t)
            rows.append([p[0], p[1], tr.z, math.atan2(tr.vy, tr.vx)])
        return np.array(rows, dtype=float).reshape(-1, 4)

    def blocking(self, exclude: Iterable[int] = ()) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """(k, 2) positions, (k,) radii [m] and ids of the confirmed objects that stand in the
        water column (:data:`BLOCKING`, and the obstacles that stand still), less the track
        ids ``exclude``."""
        skip = set(exclude)
        pts, rad, ids = [], [], []
        for cls in (*BLOCKING, OBSTACLE):
            for tr in self.confirmed(cls):
                if tr.id in skip or (cls == OBSTACLE and not self.still(tr)):
                    continue
                pts.append(tr.xy)
                rad.append(OBJECT_RADIUS_M[cls] + (STILL_MARGIN_M if cls == OBSTACLE else 0.0))
                ids.append(tr.id)
        return np.array(pts, dtype=float).reshape(-1, 2), np.array(rad, dtype=float), ids

    def track(self, track_id: int) -> Track | None:
        for trs in self.tracks.values():
            for tr in trs:
                if tr.id == track_id:
                    return tr
        return None

    def to_dict(self) -> dict[str, Any]:
        return {"tracks": {cls: [tr.to_dict() for tr in trs] for cls, trs in self.tracks.items()},
                "next_id": self.next_id}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], params: WorldModelParams = WorldModelParams(),
                  confirm: int | None = None) -> "WorldModel":
        m = cls(params, confirm)
        tracks = data.get("tracks", {}) if isinstance(data, Mapping) else {}
        for k, v in tracks.items():
            if k in m.tracks:
                # (fields a store of another version has and this one does not are left out)
                m.tracks[k] = [Track(**{f: x for f, x in tr.items() if f in _TRACK_FIELDS})
                               for tr in v]
        m.next_id = int(data.get("next_id", 1)) if isinstance(data, Mapping) else 1
        return m


# ----------------------------------------------------------------------------- pingers
@dataclass
class Bearing:
    """A pinger heard: time [s], the vehicle's position (2,) [m], the horizontal bearing in
    odom [rad], the frequency [Hz]."""

    t: float
    x: float
    y: float
    azimuth: float
    frequency_hz: float


class PingerTracker:
    """Bearings per frequency over time, their circular mean and the pinger's triangulated
    position (see the module docstring).

    baseline_m : bearings from places this far apart are intersected [m]
    min_angle_deg : and only when the bearing lines cross at least this steeply [deg]
    window_s : the circular mean is taken over the bearings of this last span [s]
    tolerance_hz : frequencies this close are the same pinger [Hz]
    """

    def __init__(self, baseline_m: float = 1.5, min_angle_deg: float = 8.0,
                 window_s: float = 3.0, tolerance_hz: float = 0.5, keep: int = 300) -> None:
        self.baseline_m = float(baseline_m)
        self.min_angle = math.radians(min_angle_deg)
        self.window_s = float(window_s)
        self.tolerance_hz = float(tolerance_hz)
        self.bearings: deque[Bearing] = deque(maxlen=keep)
        self.refused = 0

    def add(self, t: float, eta: np.ndarray, bearing: np.ndarray, frequency_hz: float) -> bool:
        """A bearing (3,) in base_link (FRD; roll and pitch taken as zero: the vehicle is held
        level) heard at ``t`` [s] from ``eta`` (6,), of the pinger at ``frequency_hz``.
        False (and counted) when it is not a direction."""
        b = np.asarray(bearing, dtype=float).reshape(-1)
        if b.shape != (3,) or not np.all(np.isfinite(b)) or math.hypot(b[0], b[1]) < 1e-6 \
                or not math.isfinite(frequency_hz):
            self.refused += 1
            return False
        az = float(eta[5]) + math.atan2(b[1], b[0])
        self.bearings.append(Bearing(float(t), float(eta[0]), float(eta[1]), wrap_to_pi(az),
                                     float(frequency_hz)))
        return True

    def of(self, frequency_hz: float, since_t: float = -math.inf) -> list[Bearing]:
        """The bearings of that pinger heard at or after ``since_t``."""
        return [b for b in self.bearings
                if abs(b.frequency_hz - frequency_hz) <= self.tolerance_hz and b.t >= since_t]

    def position(self, frequency_hz: float, since_t: float = -math.inf) -> np.ndarray | None:
        """(2,) the pinger's position from the intersection of its bearing lines [m], None
        until it has been heard from places ``baseline_m`` apart at a crossing angle of at
        least ``min_angle_deg`` (least squares: sum of (I - d d^T)(p - x_i) = 0)."""
        bs = self.of(frequency_hz, since_t)
        if len(bs) < 2:
            return None
        X = np.array([[b.x, b.y] for b in bs])
        D = np.array([[math.cos(b.azimuth), math.sin(b.azimuth)] for b in bs])
        if float(np.max(np.hypot(*(X - X[0]).T))) < self.baseline_m:
            return None
        az = np.array([b.azimuth for b in bs])
        spread = np.abs(wrap_to_pi(az - az[0]))
        if float(spread.max()) < self.min_angle:
            return None
        A = np.zeros((2, 2))
        rhs = np.zeros(2)
        for x, d in zip(X, D):
            Pm = np.eye(2) - np.outer(d, d)
            A += Pm
            rhs += Pm @ x
        if np.linalg.cond(A) > 1e6:
            return None
        p = np.linalg.solve(A, rhs)
        # in front of the lines (a pinger lies ahead of each bearing, not behind)
        if np.mean(np.sum((p - X) * D, axis=1) > 0.0) < 0.8:
            return None
        return p

    def direction(self, frequency_hz: float, since_t: float, xy: np.ndarray,
                  now: float) -> float | None:
        """The heading from ``xy`` towards the pinger [rad]: towards its triangulated position
        once there is one (farther than 1 m), else the circular mean of the bearings of the last
        ``window_s`` (heard since ``since_t``); None before any."""
        p = self.position(frequency_hz, since_t)
        if p is not None and math.hypot(p[0] - xy[0], p[1] - xy[1]) > 1.0:
            return math.atan2(p[1] - xy[1], p[0] - xy[0])
        bs = [b for b in self.of(frequency_hz, since_t) if b.t >= now - self.window_s]
        if not bs:
            return None
        return math.atan2(sum(math.sin(b.azimuth) for b in bs),
                          sum(math.cos(b.azimuth) for b in bs))


__all__ = ["ASSOCIATION_RADIUS_M", "BLOCKING", "Bearing", "CLASSES", "OBJECT_RADIUS_M",
           "OBSTACLE", "PingerTracker", "Track", "WorldModel", "WorldModelError",
           "WorldModelParams"]
