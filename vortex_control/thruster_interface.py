"""Thruster forces -> ESC pulse widths for the BlueRobotics T200 (no ROS): the measured thrust curve
at the supply voltage, its monotone inverse, and each thruster's direction, trim, dead band and
ESC channel from the vehicle file."""
from __future__ import annotations

import bisect
import os
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from vortex_common.config import ConfigError, as_float, config_path, load_yaml

#: Neutral pulse of the ESCs [us]: no thrust, and what arms a Basic ESC.
NEUTRAL_US = 1500
INTERFACE_FIELDS = ("thrust_curve", "deadband_us", "pwm_min_us", "pwm_max_us", "direction",
                    "pwm_offset_us", "esc_channel")


class InterfaceError(ValueError):
    """A malformed thrust table, interface section or force command."""


@dataclass(frozen=True)
class ThrustTable:
    """Measured thrust [N] against pulse width [us] at several supply voltages [V].

    pwm_us : (n,) increasing; voltages : (k,) increasing; thrust_N : (k, n); source : citation.
    """

    pwm_us: np.ndarray
    voltages: np.ndarray
    thrust_N: np.ndarray
    source: str

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str) -> "ThrustTable":
        """Check a table in the layout of ``config/t200_curve.yaml``."""
        try:
            pwm = np.array(data["pwm_us"], dtype=float)
            kgf_N = float(data["kgf_N"])
            rows = data["thrust_kgf"]
            volts = sorted(float(v) for v in rows)
            thrust = np.array([np.array(rows[v], dtype=float) for v in sorted(rows, key=float)])
        except KeyError as exc:
            raise ConfigError(f"{where}: missing field {exc}") from None
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: pwm_us, kgf_N and thrust_kgf must be numbers") from None
        if pwm.ndim != 1 or pwm.size < 4 or np.any(np.diff(pwm) <= 0):
            raise ConfigError(f"{where}: pwm_us must be an increasing list")
        if thrust.shape != (len(volts), pwm.size):
            raise ConfigError(f"{where}: thrust_kgf: every voltage needs {pwm.size} values")
        if not (np.all(np.isfinite(thrust)) and np.all(np.isfinite(pwm))):
            raise ConfigError(f"{where}: contains NaN or infinity")
        if pwm[0] >= NEUTRAL_US or pwm[-1] <= NEUTRAL_US:
            raise ConfigError(f"{where}: pwm_us must span the neutral {NEUTRAL_US} us")
        return cls(pwm, np.array(volts), thrust * kgf_N, str(data.get("source", where)))


def load_thrust_table(path: str | os.PathLike[str] = "t200_curve.yaml") -> ThrustTable:
    """The thrust table of ``config/t200_curve.yaml`` (or ``path``)."""
    p = config_path(path)
    return ThrustTable.from_dict(load_yaml(p), str(p))


class ThrustCurve:
    """The thrust of one T200 against pulse width at one supply voltage, made monotone, and its
    inverse.

    Between tabulated voltages the thrust at each pulse width is interpolated linearly in the
    voltage. Within ``deadband_us`` of neutral there is no thrust. Outside it, each side is
    made monotone outwards (running maximum above neutral, minimum below): the measurements
    dip by up to 0.014 kgf near full thrust, and a pulse that gives less than a smaller one is
    never wanted. :meth:`pwm` returns the smallest pulse offset that gives a force (linear
    between table points), so pwm(thrust(p)) = p at every table point where the thrust grows.

    Parameters
    ----------
    table : ThrustTable; voltage : supply voltage [V], within the table's range;
    deadband_us : half width of the ESC's dead band around neutral [us]
    """

    def __init__(self, table: ThrustTable, voltage: float, deadband_us: float = 25.0) -> None:
        v = as_float(voltage, "supply_voltage_V", low=float(table.voltages[0]),
                     high=float(table.voltages[-1]))
        db = as_float(deadband_us, "deadband_us", low=0.0, high=200.0)
        thrust = np.array([np.interp(v, table.voltages, table.thrust_N[:, i])
                           for i in range(table.pwm_us.size)])
        pwm = table.pwm_us
        self.voltage, self.deadband_us, self.source = v, db, table.source
        # above neutral: from the band edge out, the running maximum; its first point the last
        # pulse that gives no thrust (the onset), so that small forces interpolate from there
        # (or the band edge, if the measured thrust starts inside the band)
        self._p_up, self._f_up = self._branch(pwm, thrust, +1.0, db)
        self._p_dn, self._f_dn = self._branch(pwm, thrust, -1.0, db)       # outwards: decreasing
        if len(self._p_up) < 2 or len(self._p_dn) < 2 or self._f_up[-1] <= 0 or self._f_dn[-1] >= 0:
            raise ConfigError(f"{table.source}: no thrust outside the dead band of {db:g} us")

    @staticmethod
    def _branch(pwm: np.ndarray, thrust: np.ndarray, sign: float, db: float
                ) -> tuple[list[float], list[float]]:
        """One side of the curve, outwards from the band edge: pulses and the running extreme of
        sign * thrust (times sign), starting at zero thrust."""
        side = sign * (pwm - NEUTRAL_US) >= db
        order = np.flatnonzero(side)[:: 1 if sign > 0 else -1]
        p = pwm[order]
        f = np.maximum.accumulate(np.maximum(sign * thrust[order], 0.0))
        k = int(np.searchsorted(f, 0.0, side="right")) - 1
        if k < 0:                                      # thrust at the band edge already
            p = np.concatenate([[NEUTRAL_US + sign * db], p])
            f = np.concatenate([[0.0], f])
            k = 0
        return p[k:].tolist(), (sign * f[k:]).tolist()

    @property
    def f_max(self) -> float:
        """Largest forward thrust [N] (at the widest pulse)."""
        return self._f_up[-1]

    @property
    def f_min(self) -> float:
        """Largest reverse thrust [N] (negative, at the narrowest pulse)."""
        return self._f_dn[-1]

    def thrust(self, pwm_us: float) -> float:
        """The (monotone) thrust [N] at a pulse width [us] (the end values beyond the table)."""
        if pwm_us >= self._p_up[0]:
            return float(np.interp(pwm_us, self._p_up, self._f_up))
        if pwm_us <= self._p_dn[0]:
            return float(np.interp(-pwm_us, [-p for p in self._p_dn], self._f_dn))
        return 0.0

    def pwm(self, force: float) -> float:
        """The smallest pulse width [us] (away from neutral) giving ``force`` [N]; neutral for 0;
        the end of the table beyond the force limits."""
        if force > 0.0:
            p, f = self._p_up, self._f_up
        elif force < 0.0:
            p, f, force = self._p_dn, [-x for x in self._f_dn], -force
        else:
            return float(NEUTRAL_US)
        i = bisect.bisect_left(f, force)
        if i >= len(f):
            return float(p[-1])
        if i == 0:
            return float(p[0])
        return p[i - 1] + (force - f[i - 1]) / (f[i] - f[i - 1]) * (p[i] - p[i - 1])


@dataclass(frozen=True)
class InterfaceParams:
    """Each thruster's ESC, from the ``thrusters.interface`` section of vehicle.yaml.

    thrust_curve : the table file; deadband_us : half width of the ESC dead band [us];
    pwm_min_us, pwm_max_us : (m,) pulse limits [us]; direction : (m,) +1 if pulses above
    neutral give thrust along the thruster's column of T, -1 if it runs the other way
    (propeller or wiring reversed: pulses mirrored about neutral); pwm_offset_us : (m,) trim
    added to every non-neutral pulse [us]; esc_channel : (m,) the output position of each
    thruster (a permutation of 0..m-1).
    """

    thrust_curve: str
    deadband_us: float
    pwm_min_us: tuple[int, ...]
    pwm_max_us: tuple[int, ...]
    direction: tuple[int, ...]
    pwm_offset_us: tuple[int, ...]
    esc_channel: tuple[int, ...]

    @classmethod
    def from_dict(cls, data: Any, m: int, where: str) -> "InterfaceParams":
        """Check the interface section for m thrusters; ConfigError naming the field."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping with {', '.join(INTERFACE_FIELDS)}")
        for key in data:
            if key not in INTERFACE_FIELDS:
                raise ConfigError(f"{where}: unknown field '{key}' (allowed: "
                                  f"{', '.join(INTERFACE_FIELDS)})")

        def ints(key: str, default: Sequence[int], lo: int, hi: int) -> tuple[int, ...]:
            value = data.get(key, list(default))
            if (not isinstance(value, list) or len(value) != m
                    or not all(isinstance(x, int) and not isinstance(x, bool) for x in value)):
                raise ConfigError(f"{where}.{key}: expected {m} integers, got {value!r}")
            bad = [x for x in value if not lo <= x <= hi]
            if bad:
                raise ConfigError(f"{where}.{key}: {bad[0]} is outside {lo}..{hi}")
            return tuple(value)
        curve = data.get("thrust_curve", "t200_curve.yaml")
        if not isinstance(curve, str) or not curve:
            raise ConfigError(f"{where}.thrust_curve: expected a file name")
        db = as_float(data.get("deadband_us", 25.0), f"{where}.deadband_us", low=0.0, high=200.0)
        lo = ints("pwm_min_us", [1100] * m, 1000, NEUTRAL_US)
        hi = ints("pwm_max_us", [1900] * m, NEUTRAL_US, 2000)
        direction = ints("direction", [1] * m, -1, 1)
        if 0 in direction:
            raise ConfigError(f"{where}.direction: each must be +1 or -1")
        offset = ints("pwm_offset_us", [0] * m, -100, 100)
        channel = ints("esc_channel", list(range(m)), 0, m - 1)
        if sorted(channel) != list(range(m)):
            raise ConfigError(f"{where}.esc_channel: must use each channel 0..{m - 1} once")
        for j in range(m):
            if lo[j] > NEUTRAL_US - db or hi[j] < NEUTRAL_US + db:
                raise ConfigError(f"{where}: thruster {j}: pulse limits [{lo[j]}, {hi[j]}] leave "
                                  f"no thrust outside the dead band")
        return cls(curve, db, lo, hi, direction, offset, channel)


def load_interface(vehicle_file: str | os.PathLike[str], m: int) -> InterfaceParams:
    """The ``thrusters.interface`` section of a vehicle file (defaults where it is missing)."""
    p = config_path(vehicle_file)
    th = load_yaml(p).get("thrusters")
    section = th.get("interface", {}) if isinstance(th, Mapping) else {}
    return InterfaceParams.from_dict(section, m, f"{p}: thrusters.interface")


class PwmMap:
    """Forces [N] of the m thrusters (column order of T) -> pulse widths [us] in ESC channel order.

    Thruster j's pulse: neutral for exactly 0 N; else neutral + offset_j + direction_j
    (curve.pwm(f_j) - neutral), rounded to whole microseconds and held within its pulse limits.
    A force beyond what thruster j reaches within them (:attr:`f_min`, :attr:`f_max`) is
    saturated there and counted.
    """

    def __init__(self, curve: ThrustCurve, params: InterfaceParams) -> None:
        self.curve, self.params = curve, params
        self.m = m = len(params.direction)
        n = NEUTRAL_US
        lo_f, hi_f = np.zeros(m), np.zeros(m)
        for j in range(m):
            d, o = params.direction[j], params.pwm_offset_us[j]
            # the curve's pulses p that stay within [pwm_min, pwm_max] once trimmed and mirrored
            ends = [n + d * (params.pwm_min_us[j] - o - n), n + d * (params.pwm_max_us[j] - o - n)]
            lo_f[j], hi_f[j] = curve.thrust(min(ends)), curve.thrust(max(ends))
        self.f_min, self.f_max = lo_f, hi_f
        self._slot = list(params.esc_channel)
        self.saturated = 0

    def neutral(self) -> list[int]:
        """Neutral pulses on every channel."""
        return [NEUTRAL_US] * self.m

    def pulses(self, forces: Sequence[float]) -> list[int]:
        """The pulse of each ESC channel [us] for the thruster forces (m,) [N]."""
        if len(forces) != self.m:
            raise InterfaceError(f"forces: expected {self.m} values, got {len(forces)}")
        p = self.params
        out = [NEUTRAL_US] * self.m
        for j, f in enumerate(forces):
            f = float(f)
            if not np.isfinite(f):
                raise InterfaceError(f"forces: thruster {j} is {f}")
            if f == 0.0:
                continue
            if f > self.f_max[j] or f < self.f_min[j]:
                self.saturated += 1
                f = min(max(f, self.f_min[j]), self.f_max[j])
            us = NEUTRAL_US + p.pwm_offset_us[j] + p.direction[j] * (self.curve.pwm(f) - NEUTRAL_US)
            out[self._slot[j]] = int(min(max(round(us), p.pwm_min_us[j]), p.pwm_max_us[j]))
        return out
