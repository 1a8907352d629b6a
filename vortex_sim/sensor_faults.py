"""Health conditions a mission scenario injects (``leak_at_s``, ``battery``,
``odometry_outages_s``, ``perception_outages_s``): their checked form and what each says at a
given sim time, for the in-process mission loop and the simulator and perception nodes alike
(no ROS)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from vortex_common.config import ConfigError, as_float

#: The scenario fields read here.
SENSOR_FAULT_FIELDS = ("leak_at_s", "battery", "odometry_outages_s", "perception_outages_s")
BATTERY_FIELDS = ("start_percent", "drain_percent_per_min", "full_v", "empty_v")


@dataclass(frozen=True)
class Battery:
    """A battery that drains linearly in sim time: ``start_percent`` [%] at t = 0, less
    ``drain_percent_per_min`` [%/min], never below 0; its voltage linear in the charge between
    ``empty_v`` (0 %) and ``full_v`` (100 %) [V] (a 4S lithium pack: 13.2 to 16.8 V)."""

    start_percent: float = 100.0
    drain_percent_per_min: float = 0.0
    full_v: float = 16.8
    empty_v: float = 13.2

    def percent(self, t: float) -> float:
        """State of charge at sim time ``t`` [s] [%]."""
        return max(0.0, self.start_percent - self.drain_percent_per_min * t / 60.0)

    def voltage(self, t: float) -> float:
        """Voltage at sim time ``t`` [V]."""
        return self.empty_v + (self.full_v - self.empty_v) * self.percent(t) / 100.0


@dataclass(frozen=True)
class SensorFaults:
    """What a scenario injects into the vehicle's health.

    leak_at_s : the leak sensor reports water from this sim time on [s] (None: never);
    battery : the battery (None: no battery reported); odometry_outages_s : windows [start,
    end) of sim time in which no odometry is published [s]; perception_outages_s : windows in
    which perception publishes nothing at all (its process hangs or died), unlike a dropout, in
    which the cameras report that they saw nothing.
    """

    leak_at_s: float | None = None
    battery: Battery | None = None
    odometry_outages_s: tuple[tuple[float, float], ...] = ()
    perception_outages_s: tuple[tuple[float, float], ...] = ()

    @property
    def active(self) -> bool:
        return (self.leak_at_s is not None or self.battery is not None
                or bool(self.odometry_outages_s) or bool(self.perception_outages_s))

    def leak(self, t: float) -> bool:
        """Whether the leak sensor reports water at sim time ``t`` [s]."""
        return self.leak_at_s is not None and t >= self.leak_at_s

    def odometry_out(self, t: float) -> bool:
        return any(a <= t < b for a, b in self.odometry_outages_s)

    def perception_out(self, t: float) -> bool:
        return any(a <= t < b for a, b in self.perception_outages_s)


def _windows(data: Any, where: str) -> tuple[tuple[float, float], ...]:
    if data is None:
        return ()
    if not isinstance(data, list):
        raise ConfigError(f"{where}: expected a list of [start, end] windows [s]")
    out = []
    for k, w in enumerate(data):
        if not isinstance(w, list) or len(w) != 2:
            raise ConfigError(f"{where}[{k}]: expected [start, end] [s]")
        a = as_float(w[0], f"{where}[{k}][0]", low=0.0)
        b = as_float(w[1], f"{where}[{k}][1]", low=0.0)
        if not b > a:
            raise ConfigError(f"{where}[{k}]: end must be after start, got [{a:g}, {b:g}]")
        out.append((a, b))
    return tuple(out)


def sensor_faults_from_dict(data: Mapping[str, Any], source: str) -> SensorFaults:
    """The sensor faults of a scenario mapping (its other fields are ignored); a ConfigError
    names the field."""
    leak = data.get("leak_at_s")
    leak_at = None if leak is None else as_float(leak, f"{source}: leak_at_s", low=0.0)
    battery = None
    raw = data.get("battery")
    if raw is not None:
        if not isinstance(raw, Mapping):
            raise ConfigError(f"{source}: battery: expected a mapping of "
                              f"{', '.join(BATTERY_FIELDS)}")
        for key in raw:
            if key not in BATTERY_FIELDS:
                raise ConfigError(f"{source}: battery: unknown field '{key}' (allowed: "
                                  f"{', '.join(BATTERY_FIELDS)})")
        d = Battery()
        battery = Battery(
            start_percent=as_float(raw.get("start_percent", d.start_percent),
                                   f"{source}: battery.start_percent", low=0.0, high=100.0),
            drain_percent_per_min=as_float(raw.get("drain_percent_per_min",
                                                   d.drain_percent_per_min),
                                           f"{source}: battery.drain_percent_per_min",
                                           low=0.0, high=100.0),
            full_v=as_float(raw.get("full_v", d.full_v), f"{source}: battery.full_v", low=0.0,
                            high=100.0),
            empty_v=as_float(raw.get("empty_v", d.empty_v), f"{source}: battery.empty_v",
                             low=0.0, high=100.0))
        if not battery.full_v > battery.empty_v:
            raise ConfigError(f"{source}: battery.full_v: must be above empty_v")
    faults = SensorFaults(leak_at_s=leak_at, battery=battery,
                          odometry_outages_s=_windows(data.get("odometry_outages_s"),
                                                      f"{source}: odometry_outages_s"),
                          perception_outages_s=_windows(data.get("perception_outages_s"),
                                                        f"{source}: perception_outages_s"))
    if faults.active and data.get("mission") is None:
        given = [k for k in SENSOR_FAULT_FIELDS if data.get(k) is not None]
        raise ConfigError(f"{source}: {given[0]}: only with a mission (the supervisor responds)")
    return faults


def windows_text(windows: tuple[tuple[float, float], ...]) -> str:
    """``"a-b, c-d"`` (a node parameter's form; :func:`parse_windows` reads it back)."""
    return ", ".join(f"{a!r}-{b!r}" for a, b in windows)


def parse_windows(text: str) -> tuple[tuple[float, float], ...]:
    """Inverse of :func:`windows_text`; a ValueError naming the bad window."""
    out = []
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        a, sep, b = item.partition("-")
        try:
            lo, hi = float(a), float(b)
        except ValueError:
            raise ValueError(f"'{item}' is not start-end in seconds") from None
        if not sep or not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
            raise ValueError(f"'{item}' is not start-end with 0 <= start < end")
        out.append((lo, hi))
    return tuple(out)
