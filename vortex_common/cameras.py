"""The cameras' detection zones (thesis sec. 5.2.1) and frame rate (no ROS): config/vehicle.yaml's
``cameras`` section, and the one table of their limits and meanings that the perception
emulator, the mission manager and its world model (and their nodes' parameters) share."""
from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field

from .config import ConfigError, as_float, config_path, load_yaml

#: Each zone field and the camera rate: (lowest, highest, what it is).
CAMERA_FIELDS: dict[str, tuple[float, float, str]] = {
    "front_range_m": (0.01, 1000.0, "front camera: 3-D range [m] (sec. 5.2.1)"),
    "front_half_angle_deg": (0.01, 180.0, "front camera: half the horizontal field of view "
                             "about the surge axis [deg] (sec. 5.2.1)"),
    "bottom_radius_m": (0.01, 1000.0, "bottom camera: horizontal radius below the vehicle [m] "
                        "(sec. 5.2.1)"),
    "rate_hz": (0.1, 1000.0, "camera frames per second [Hz]"),
}
ZONE_FIELDS = ("front_range_m", "front_half_angle_deg", "bottom_radius_m")


@functools.lru_cache(maxsize=8)
def load_cameras(path: str | os.PathLike[str] = "vehicle.yaml") -> dict[str, float]:
    """The ``cameras`` section of a vehicle file (a path or a name in config/), checked against
    :data:`CAMERA_FIELDS`: ``{field: value}``."""
    p = config_path(path)
    section = load_yaml(p).get("cameras")
    if not isinstance(section, dict):
        raise ConfigError(f"{p}: cameras: expected a mapping of {', '.join(CAMERA_FIELDS)}")
    unknown = sorted(set(section) - set(CAMERA_FIELDS))
    if unknown:
        raise ConfigError(f"{p}: cameras.{unknown[0]}: unknown field (allowed: "
                          f"{', '.join(CAMERA_FIELDS)})")
    out = {}
    for name, (low, high, _what) in CAMERA_FIELDS.items():
        if name not in section:
            raise ConfigError(f"{p}: cameras: missing field '{name}'")
        out[name] = as_float(section[name], f"{p}: cameras.{name}", low=low, high=high)
    return out


def _default(name: str):
    return field(default_factory=lambda: load_cameras()[name])


@dataclass(frozen=True)
class CameraZones:
    """Detection zones of sec. 5.2.1; every field defaults to config/vehicle.yaml's.

    front_range_m : float          3-D range of the front camera [m]
    front_half_angle_deg : float   half the horizontal field of view about the surge axis [deg]
    bottom_radius_m : float        horizontal radius of the bottom camera's zone [m]
    """

    front_range_m: float = _default("front_range_m")
    front_half_angle_deg: float = _default("front_half_angle_deg")
    bottom_radius_m: float = _default("bottom_radius_m")

    def __post_init__(self) -> None:
        for name in ZONE_FIELDS:
            low, high, _what = CAMERA_FIELDS[name]
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)
                                           and low <= v <= high):
                raise ValueError(f"{name}: must be a finite number in [{low:g}, {high:g}], "
                                 f"got {v!r}")


def camera_rate_hz() -> float:
    """config/vehicle.yaml's camera frame rate [Hz]."""
    return load_cameras()["rate_hz"]


def camera_param_rows(fields: tuple[str, ...] = tuple(CAMERA_FIELDS)
                      ) -> list[tuple[str, float, str, float, float]]:
    """(parameter name, default, description, low, high) of ``fields``, the rows of a node's
    parameter table (the rate's parameter is ``camera_rate_hz``)."""
    cams = load_cameras()
    return [("camera_rate_hz" if f == "rate_hz" else f, cams[f], CAMERA_FIELDS[f][2],
             CAMERA_FIELDS[f][0], CAMERA_FIELDS[f][1]) for f in fields]
