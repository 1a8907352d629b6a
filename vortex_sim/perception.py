"""Simulated perception (no ROS): what the vehicle's cameras and hydrophones would report in a
world, thesis sec. 2.5.4-2.5.5 and the detection zones of sec. 5.2.1.

Front camera: a point is seen when its 3-D distance from the vehicle is at most
``front_range_m`` (5 m) and the horizontal bearing from the surge axis (heading psi; roll and
pitch ignored) to it is within +-``front_half_angle_deg`` (20 deg). Bottom camera: a point
below the vehicle (z greater than the vehicle's) within ``bottom_radius_m`` (5 m) horizontally.
A class reports what either camera sees; obstacles come from the front camera only.

Optional realism (:class:`Realism`, off unless given): position and yaw noise, missed
detections, dropout windows and false positives, drawn from a generator seeded by
``(seed, t_ns)`` so that :meth:`Perception.observe` is a pure function of (t_ns, eta, seed).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from vortex_common.angles import wrap_to_pi
from vortex_common.cameras import CAMERA_FIELDS, CameraZones, camera_rate_hz, load_cameras
from vortex_common.model import rotation_matrix

from .world import CLASSES, World

NS = 1_000_000_000


# ----------------------------------------------------------------------------- zones
def in_front_zone(eta: Sequence[float], points: np.ndarray, zones: CameraZones) -> np.ndarray:
    """Which of ``points`` (n, 3) in odom the front camera sees from pose ``eta`` (6,): within
    ``front_range_m`` (3-D) and with the horizontal bearing from the heading psi within
    +-``front_half_angle_deg`` (boundaries included; a point straight above or below has no
    bearing and is not seen), (n,) bool."""
    p = np.atleast_2d(np.asarray(points, dtype=float))
    d = p - np.asarray(eta[:3], dtype=float)
    horizontal = np.hypot(d[:, 0], d[:, 1])
    bearing = np.abs(wrap_to_pi(np.arctan2(d[:, 1], d[:, 0]) - eta[5]))
    return ((np.linalg.norm(d, axis=1) <= zones.front_range_m) & (horizontal > 0.0)
            & (bearing <= math.radians(zones.front_half_angle_deg)))


def in_bottom_zone(eta: Sequence[float], points: np.ndarray, zones: CameraZones) -> np.ndarray:
    """Which of ``points`` (n, 3) the bottom camera sees from ``eta`` (6,): below the vehicle
    (z greater than its z) and within ``bottom_radius_m`` horizontally, (n,) bool."""
    p = np.atleast_2d(np.asarray(points, dtype=float))
    d = p - np.asarray(eta[:3], dtype=float)
    return (d[:, 2] > 0.0) & (np.hypot(d[:, 0], d[:, 1]) <= zones.bottom_radius_m)


def in_view(eta: Sequence[float], points: np.ndarray, zones: CameraZones) -> np.ndarray:
    """Seen by either camera, (n,) bool."""
    return in_front_zone(eta, points, zones) | in_bottom_zone(eta, points, zones)


# ----------------------------------------------------------------------------- realism
@dataclass(frozen=True)
class Realism:
    """Imperfections of the simulated perception (all off by default).

    position_noise_m : float   standard deviation of the position error, per axis [m]
    yaw_noise_deg : float      standard deviation of the yaw error [deg]
    bearing_noise_deg : float  standard deviation of the pinger bearing's azimuth and
                               elevation errors [deg]
    miss_probability : float   chance that a seen object or obstacle is not reported
    false_positive_probability : float
                               chance per camera frame and class (and for the obstacles) of one
                               spurious detection somewhere in the front zone
    dropouts_s : tuple of (start, end)
                               sim-time windows [s] (start inclusive, end exclusive) in which
                               the cameras report nothing (the pinger still works)

    How a camera's errors grow (each adds to the value above; 0 = it does not grow):

    position_noise_per_m : float   [m per m of range]: sigma = position_noise_m + this r + ...
    position_noise_per_deg : float [m per deg off the camera's axis]: ... + this a
    yaw_noise_per_m : float        [deg per m of range]
    miss_per_m : float             [per m of range]: p = miss_probability + this r + ...
    miss_per_deg : float           [per deg off the camera's axis]: ... + this a (p <= 1)

    r is the 3-D range to the detection [m], a its angle off the axis of the camera that sees
    it best [deg] (front: the horizontal bearing from the surge axis; bottom: from straight
    down).

    Drawn dropouts and pinger multipath:

    dropout_rate_per_min : float   chance per minute of sim time that a dropout window starts
                                   in it (at a time uniform within the minute), drawn from the
                                   seed and the minute only: windows that need no course times
    dropout_duration_s : float     the length of such a window [s] (<= 60)
    bearing_outlier_probability : float
                                   chance per frame that a pinger's bearing is a reflection:
                                   its azimuth error uniform in [-180, 180) deg
    """

    position_noise_m: float = 0.0
    yaw_noise_deg: float = 0.0
    bearing_noise_deg: float = 0.0
    miss_probability: float = 0.0
    false_positive_probability: float = 0.0
    dropouts_s: tuple[tuple[float, float], ...] = ()
    position_noise_per_m: float = 0.0
    position_noise_per_deg: float = 0.0
    yaw_noise_per_m: float = 0.0
    miss_per_m: float = 0.0
    miss_per_deg: float = 0.0
    dropout_rate_per_min: float = 0.0
    dropout_duration_s: float = 0.0
    bearing_outlier_probability: float = 0.0

    def __post_init__(self) -> None:
        for name in ("position_noise_m", "yaw_noise_deg", "bearing_noise_deg",
                     "position_noise_per_m", "position_noise_per_deg", "yaw_noise_per_m",
                     "miss_per_m", "miss_per_deg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
        for name in ("miss_probability", "false_positive_probability", "dropout_rate_per_min",
                     "bearing_outlier_probability"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"{name}: must be in [0, 1], got {v!r}")
        if not (math.isfinite(self.dropout_duration_s) and 0.0 <= self.dropout_duration_s <= 60.0):
            raise ValueError(f"dropout_duration_s: must be in [0, 60] s, got "
                             f"{self.dropout_duration_s!r}")
        if (self.dropout_rate_per_min > 0.0) != (self.dropout_duration_s > 0.0):
            raise ValueError("dropout_duration_s: give dropout_rate_per_min and "
                             "dropout_duration_s together (both > 0, or both 0)")
        for k, w in enumerate(self.dropouts_s):
            if (len(w) != 2 or not all(math.isfinite(x) for x in w) or w[0] < 0.0
                    or w[1] <= w[0]):
                raise ValueError(f"dropouts_s[{k}]: expected [start, end] with 0 <= start < end "
                                 f"[s], got {list(w)}")

    @property
    def active(self) -> bool:
        return self != Realism()

    @property
    def grows(self) -> bool:
        """Whether noise or misses depend on range or angle."""
        return any((self.position_noise_per_m, self.position_noise_per_deg, self.yaw_noise_per_m,
                    self.miss_per_m, self.miss_per_deg))

    def dropped(self, t: float, seed: int = 0) -> bool:
        """Whether sim time ``t`` [s] is in a dropout window: one of ``dropouts_s``, or one drawn
        from ``seed`` (:meth:`drawn_dropouts`)."""
        if any(a <= t < b for a, b in self.dropouts_s):
            return True
        if self.dropout_rate_per_min == 0.0:
            return False
        m = int(math.floor(t / 60.0))
        return any(a <= t < b for a, b in self.drawn_dropouts(seed, max(m - 1, 0), m + 1))

    def drawn_dropouts(self, seed: int, first_min: int, end_min: int) -> list[tuple[float, float]]:
        """The windows [s] drawn from ``seed`` that start in the minutes ``first_min`` ..
        ``end_min - 1`` of sim time: per minute k, from ``default_rng([seed, k, DROPOUT_KEY])``
        alone, one window with probability ``dropout_rate_per_min``, starting uniformly within
        the minute, ``dropout_duration_s`` long."""
        out = []
        for k in range(first_min, end_min):
            u, at = np.random.default_rng([seed, k, DROPOUT_KEY]).random(2)
            if u < self.dropout_rate_per_min:
                a = 60.0 * (k + at)
                out.append((a, a + self.dropout_duration_s))
        return out


#: The third word of the seeds of the drawn dropouts (a frame's draws are seeded by two words,
#: (seed, t_ns), so these streams are never a frame's).
DROPOUT_KEY = 0x64726F70
#: The third word of the seeds of the pinger's multipath draws.
OUTLIER_KEY = 0x6D756C74


def parse_dropouts(text: str) -> tuple[tuple[float, float], ...]:
    """``"start:end, start:end"`` [s] -> windows (the node parameter's form); ValueError naming
    the bad item."""
    out = []
    for item in (x.strip() for x in text.replace(";", ",").split(",")):
        if not item:
            continue
        a, sep, b = item.partition(":")
        try:
            if not sep:
                raise ValueError
            out.append((float(a), float(b)))
        except ValueError:
            raise ValueError(f"dropouts_s: '{item}' is not start:end in seconds") from None
    windows = tuple(out)
    Realism(dropouts_s=windows)           # checks them
    return windows


def format_dropouts(windows: Sequence[Sequence[float]]) -> str:
    """Inverse of :func:`parse_dropouts`."""
    return ", ".join(f"{float(a)!r}:{float(b)!r}" for a, b in windows)


# ----------------------------------------------------------------------------- observation
@dataclass(frozen=True)
class Observation:
    """What perception reports at one camera frame.

    t_ns : int                 the odometry stamp it was made from [ns]
    eta : (6,)                 the vehicle's pose then
    objects : dict             class -> (n, 4) [x, y, z, yaw] in odom [m, rad] per detection
                               (every class of :data:`vortex_sim.world.CLASSES`, empty (0, 4)
                               when nothing of it was seen)
    obstacles : (k, 4)         [x, y, z, yaw of its velocity] of the obstacles in the front zone
    """

    t_ns: int
    eta: np.ndarray
    objects: dict[str, np.ndarray]
    obstacles: np.ndarray
    _pingers: tuple = field(default=(), repr=False)
    _bearing_noise: tuple = field(default=(), repr=False)

    def pinger_bearing(self, frequency_hz: float, tolerance_hz: float = 0.5) -> np.ndarray | None:
        """(3,) unit vector in base_link (FRD) from the vehicle towards the pinger of this
        frequency (within ``tolerance_hz``), or None when there is no such pinger (or the
        vehicle is at it)."""
        for k, (pos, f) in enumerate(self._pingers):
            if abs(f - frequency_hz) <= tolerance_hz:
                d = rotation_matrix(*self.eta[3:6]).T @ (pos - self.eta[:3])
                n = float(np.linalg.norm(d))
                if n == 0.0:
                    return None
                d = d / n
                if self._bearing_noise:
                    d_az, d_el = self._bearing_noise[k]
                    az = math.atan2(d[1], d[0]) + d_az
                    el = math.asin(max(-1.0, min(1.0, d[2]))) + d_el
                    d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                                  math.sin(el)])
                return d
        return None


class Perception:
    """The perception emulator of a world.

    Parameters
    ----------
    world : World
    zones : CameraZones
    realism : Realism or None   (None: exact, no random draws)
    seed : int >= 0             seeds the draws with ``(seed, t_ns)``
    """

    def __init__(self, world: World, zones: CameraZones | None = None,
                 realism: Realism | None = None, seed: int = 0) -> None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed: must be an integer >= 0, got {seed!r}")
        self.world = world
        self.zones = zones if zones is not None else CameraZones()
        self.realism = realism if realism is not None and realism.active else None
        self.seed = int(seed)
        self._objects = {c: world.objects_of(c) for c in CLASSES}
        self._pingers = tuple((p.position, p.frequency_hz) for p in world.pingers)

    def truth(self, cls: str, t: float, eta: Sequence[float]) -> np.ndarray:
        """(n, 4) [x, y, z, yaw] of every reference point of class ``cls`` at sim time ``t``
        [s], the yaws as seen from ``eta``: the normal of the face the vehicle sees, pointing
        away from the vehicle (gate, buoy, torpedo board); the second section (path marker);
        the frame's long axis (bin); 0 (octagon)."""
        rows = []
        objs = self._objects[cls]
        if cls == "bin":                 # the open bin first
            objs = sorted(objs, key=lambda o: o.kind != "open")
        p_v = np.asarray(eta[:3], dtype=float)
        for o in objs:
            if o.faces:
                # the face whose outward normal points most towards the vehicle ...
                faces = np.asarray(o.faces) + o.spin * t
                to_v = p_v[:2] - o.position[:2]
                k = int(np.argmax(np.cos(faces) * to_v[0] + np.sin(faces) * to_v[1]))
                yaw = float(wrap_to_pi(faces[k] + math.pi))   # ... turned to point away from it
            else:
                yaw = o.yaw_at(t) if cls != "octagon" else 0.0
            for r in o.refs:
                rows.append((r[0], r[1], r[2], yaw))
        return np.array(rows, dtype=float).reshape(-1, 4)

    def observe(self, t_ns: int, eta: Sequence[float]) -> Observation:
        """What the cameras see and where the pingers are, from pose ``eta`` (6,) [x, y, z, phi,
        theta, psi] at sim time ``t_ns`` [ns]."""
        eta = np.asarray(eta, dtype=float)
        if eta.shape != (6,) or not np.all(np.isfinite(eta)):
            raise ValueError(f"eta: expected 6 finite values, got {eta!r}")
        t = t_ns / NS
        truths = [self.truth(cls, t, eta) for cls in CLASSES]
        states = self.world.obstacle_states(t)
        # the zones of every point at once (each row's test is on that row alone)
        points = np.concatenate([a[:, :3] for a in truths] + [states[:, :3]])
        front = in_front_zone(eta, points, self.zones)
        seen = front[:len(points) - len(states)] | in_bottom_zone(
            eta, points[:len(points) - len(states)], self.zones)
        objects = {}
        k = 0
        for cls, truth in zip(CLASSES, truths):
            objects[cls] = truth[seen[k:k + len(truth)]]
            k += len(truth)
        obstacles = states[front[k:]]
        rz = self.realism
        if rz is None:
            return Observation(int(t_ns), eta, objects, obstacles, self._pingers)
        # The draws, always in the same order and sizes, from a generator of (seed, t_ns) only.
        rng = np.random.default_rng([self.seed, int(t_ns)])
        noise = []
        for k in range(len(self._pingers)):
            noise.append(tuple(math.radians(rz.bearing_noise_deg) * rng.standard_normal(2)))
        if rz.bearing_outlier_probability > 0.0:
            # a reflection off the basin's wall: the bearing of an image of the pinger, any way
            multipath = np.random.default_rng([self.seed, int(t_ns), OUTLIER_KEY])
            for k in range(len(noise)):
                u, az = multipath.random(2)
                if u < rz.bearing_outlier_probability:
                    noise[k] = (2.0 * math.pi * (az - 0.5), noise[k][1])
        dropped = rz.dropped(t, self.seed)
        out = {}
        for cls in CLASSES:
            out[cls] = self._imperfect(objects[cls], eta, rng, rz, dropped)
        obstacles = self._imperfect(obstacles, eta, rng, rz, dropped)
        return Observation(int(t_ns), eta, out, obstacles, self._pingers, tuple(noise))

    def view_geometry(self, eta: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The 3-D range [m] (n,) from the vehicle at ``eta`` to each of ``points`` (n, 3), and
        its angle [deg] (n,) off the axis of the camera that sees it best: the front camera's
        (the horizontal bearing from the surge axis) where it is in the front zone, the bottom
        camera's (from straight down) where it is in the bottom zone, the smaller where both."""
        p = np.atleast_2d(np.asarray(points, dtype=float)).reshape(-1, 3)
        d = p - eta[:3]
        r = np.linalg.norm(d, axis=1)
        horizontal = np.hypot(d[:, 0], d[:, 1])
        ahead = np.degrees(np.abs(wrap_to_pi(np.arctan2(d[:, 1], d[:, 0]) - eta[5])))
        down = np.degrees(np.arctan2(horizontal, d[:, 2]))
        front = in_front_zone(eta, p, self.zones)
        bottom = in_bottom_zone(eta, p, self.zones)
        off = np.where(front & bottom, np.minimum(ahead, down), np.where(front, ahead, down))
        return r, off

    def _imperfect(self, seen: np.ndarray, eta: np.ndarray, rng: np.random.Generator,
                   rz: Realism, dropped: bool) -> np.ndarray:
        n = len(seen)
        u_miss = rng.random(n)
        z_pos = rng.standard_normal((n, 3))
        z_yaw = rng.standard_normal(n)
        fp, fp_range, fp_bearing, fp_dz, fp_yaw = rng.random(5)
        if dropped:
            return np.zeros((0, 4))
        if rz.grows:
            r, off = self.view_geometry(eta, seen[:, :3])
            miss = np.minimum(rz.miss_probability + rz.miss_per_m * r + rz.miss_per_deg * off, 1.0)
            sigma = rz.position_noise_m + rz.position_noise_per_m * r + rz.position_noise_per_deg * off
            keep = u_miss >= miss
            dp = sigma[:, None] * z_pos
            dyaw = np.radians(rz.yaw_noise_deg + rz.yaw_noise_per_m * r) * z_yaw
        else:                                  # (the draws of the constant fields, as before)
            keep = u_miss >= rz.miss_probability
            dp = rz.position_noise_m * z_pos
            dyaw = math.radians(rz.yaw_noise_deg) * z_yaw
        rows = seen.copy()
        rows[:, :3] += dp
        rows[:, 3] = wrap_to_pi(rows[:, 3] + dyaw)
        rows = rows[keep]
        if fp < rz.false_positive_probability:
            # somewhere in the front zone: depth offset (up to 1 m), bearing and horizontal
            # range drawn uniformly, the range so that the point is within the 3-D range
            zr = self.zones
            z = min(max(eta[2] + (2.0 * fp_dz - 1.0), 0.0), self.world.basin.bottom)
            r_max = math.sqrt(max(zr.front_range_m ** 2 - (z - eta[2]) ** 2, 0.0))
            r = fp_range * r_max
            b = eta[5] + (2.0 * fp_bearing - 1.0) * math.radians(zr.front_half_angle_deg)
            ghost = [eta[0] + r * math.cos(b), eta[1] + r * math.sin(b), z,
                     float(wrap_to_pi(2.0 * math.pi * fp_yaw))]
            rows = np.vstack([rows, ghost])
        return rows.reshape(-1, 4)


# ----------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class PerceptionSettings:
    """A scenario's ``perception:`` block: zones, realism, seed, camera rate [Hz], the pinger
    frequency before the mission selects one [Hz] (0: the world's first)."""

    zones: CameraZones = field(default_factory=CameraZones)
    realism: Realism = Realism()
    seed: int = 0
    camera_rate_hz: float = field(default_factory=camera_rate_hz)
    pinger_frequency_hz: float = 0.0

    def as_parameters(self) -> dict:
        """The perception node's parameters (vortex_sim/perception_node.py) of these settings."""
        z, r = self.zones, self.realism
        return {"camera_rate_hz": float(self.camera_rate_hz), "front_range_m": float(z.front_range_m),
                "front_half_angle_deg": float(z.front_half_angle_deg),
                "bottom_radius_m": float(z.bottom_radius_m),
                "pinger_frequency_hz": float(self.pinger_frequency_hz), "seed": int(self.seed),
                **{k: float(getattr(r, k)) for k in REALISM_NUMBERS},
                "dropouts_s": format_dropouts(r.dropouts_s)}


#: The realism's number fields (a scenario's perception block and the node's parameters alike).
REALISM_NUMBERS = ("position_noise_m", "yaw_noise_deg", "bearing_noise_deg", "miss_probability",
                   "false_positive_probability", "position_noise_per_m",
                   "position_noise_per_deg", "yaw_noise_per_m", "miss_per_m", "miss_per_deg",
                   "dropout_rate_per_min", "dropout_duration_s", "bearing_outlier_probability")
#: Upper bounds of the realism's numbers (the lower bound is 0; probabilities end at 1).
REALISM_HIGH = {"position_noise_m": 100.0, "yaw_noise_deg": 180.0, "bearing_noise_deg": 90.0,
                "miss_probability": 1.0, "false_positive_probability": 1.0,
                "position_noise_per_m": 10.0, "position_noise_per_deg": 10.0,
                "yaw_noise_per_m": 180.0, "miss_per_m": 1.0, "miss_per_deg": 1.0,
                "dropout_rate_per_min": 1.0, "dropout_duration_s": 60.0,
                "bearing_outlier_probability": 1.0}

#: Named realism presets (``perception: {preset: realistic}``); a field given beside the preset
#: overrides the preset's. The numbers and their sources: docs/perception.md, "Perception presets".
PRESETS: dict[str, dict[str, float]] = {
    "none": {},
    "realistic": {"position_noise_m": 0.05, "position_noise_per_m": 0.03,
                  "position_noise_per_deg": 0.002, "yaw_noise_deg": 3.0, "yaw_noise_per_m": 1.0,
                  "miss_probability": 0.05, "miss_per_m": 0.04, "miss_per_deg": 0.005,
                  "false_positive_probability": 0.005, "dropout_rate_per_min": 0.3,
                  "dropout_duration_s": 1.0, "bearing_noise_deg": 3.0,
                  "bearing_outlier_probability": 0.02},
    "harsh": {"position_noise_m": 0.10, "position_noise_per_m": 0.06,
              "position_noise_per_deg": 0.004, "yaw_noise_deg": 6.0, "yaw_noise_per_m": 2.0,
              "miss_probability": 0.10, "miss_per_m": 0.08, "miss_per_deg": 0.01,
              "false_positive_probability": 0.02, "dropout_rate_per_min": 0.6,
              "dropout_duration_s": 3.0, "bearing_noise_deg": 8.0,
              "bearing_outlier_probability": 0.05},
}

PERCEPTION_FIELDS = ("preset", "seed", "camera_rate_hz", "pinger_frequency_hz", "front_range_m",
                     "front_half_angle_deg", "bottom_radius_m", *REALISM_NUMBERS, "dropouts_s")


def settings_from_dict(data, where: str) -> PerceptionSettings:
    """Check a scenario's ``perception:`` mapping (:data:`PERCEPTION_FIELDS`); ConfigError
    naming ``where`` and the field."""
    from vortex_common.config import ConfigError, as_float
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping of {', '.join(PERCEPTION_FIELDS)}")
    for key in data:
        if key not in PERCEPTION_FIELDS:
            raise ConfigError(f"{where}.{key}: unknown field (allowed: "
                              f"{', '.join(PERCEPTION_FIELDS)})")
    preset = data.get("preset", "none")
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ConfigError(f"{where}.preset: {preset!r} is not one of {', '.join(PRESETS)}")
    data = {**PRESETS[preset], **data}           # the fields given override the preset's
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**31:
        raise ConfigError(f"{where}.seed: expected an integer in 0..2^31-1, got {seed!r}")
    windows = data.get("dropouts_s", [])
    if not isinstance(windows, list):
        raise ConfigError(f"{where}.dropouts_s: expected a list of [start, end] pairs [s]")
    pairs = []
    for k, w in enumerate(windows):
        if not isinstance(w, list) or len(w) != 2:
            raise ConfigError(f"{where}.dropouts_s[{k}]: expected [start, end] [s], got {w!r}")
        pairs.append(tuple(as_float(v, f"{where}.dropouts_s[{k}]") for v in w))

    def num(key, default, **kw):
        return as_float(data.get(key, default), f"{where}.{key}", **kw)
    try:
        cams = load_cameras()
        zones = CameraZones(*(num(k, cams[k], high=CAMERA_FIELDS[k][1])
                              for k in ("front_range_m", "front_half_angle_deg",
                                        "bottom_radius_m")))
        realism = Realism(**{k: num(k, 0.0, high=REALISM_HIGH[k]) for k in REALISM_NUMBERS},
                          dropouts_s=tuple(pairs))
    except ConfigError:
        raise
    except ValueError as exc:
        raise ConfigError(f"{where}.{exc}") from None
    return PerceptionSettings(zones=zones, realism=realism, seed=seed,
                              camera_rate_hz=num("camera_rate_hz", cams["rate_hz"],
                                                 low=CAMERA_FIELDS["rate_hz"][0],
                                                 high=CAMERA_FIELDS["rate_hz"][1]),
                              pinger_frequency_hz=num("pinger_frequency_hz", 0.0, low=0.0,
                                                      high=1e7))
