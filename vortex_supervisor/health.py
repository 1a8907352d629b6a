"""Health that changes what the mission does: the vehicle's conditions (a leak, a low battery,
stale odometry, silent perception, a silent risk manager, a thruster lost), each with the
response the mission file declares, judged from what the node hears (no ROS).

The mission file's ``health:`` section names a response per condition (:data:`RESPONSES`):

- ``surface``: rise to the surface at once (Aborting/Surface, no hold first), then
  ``MissionFailed: <condition>: <reason>``;
- ``finish_task``: the current task runs to its end, then the vehicle surfaces as above;
- ``hold``: the mission pauses (its clocks stand still) and the vehicle holds where it is (DP)
  while the condition lasts; then the mission goes on (a path is planned again from there);
- ``hold_then_abort``: hold as above; still there after ``hold_s``: the mission aborts
  (Aborting/Hold, Aborting/Surface, MissionFailed naming it);
- ``abort``: the abort at once;
- ``continue_if_capable`` (thrusters only): go on while the thrusters left still reach the
  mission's ``needs`` (the allocator's largest pure wrench per DOF, both ways), else surface;
- ``report``: only on /diagnostics.

:class:`HealthMonitor` turns a :class:`HealthInputs` snapshot into the active conditions and
their reasons; :class:`~.mission.MissionManager` applies the responses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from vortex_common.config import ConfigError

LEAK, BATTERY_LOW, ODOMETRY_STALE = "leak", "battery_low", "odometry_stale"
PERCEPTION_SILENT, RISK_MANAGER_SILENT, THRUSTER_LOST = (
    "perception_silent", "risk_manager_silent", "thruster_lost")
#: The conditions, in the order they are reported.
CONDITIONS = (LEAK, BATTERY_LOW, ODOMETRY_STALE, PERCEPTION_SILENT, RISK_MANAGER_SILENT,
              THRUSTER_LOST)

SURFACE, FINISH_TASK, HOLD, HOLD_THEN_ABORT, ABORT, CONTINUE_IF_CAPABLE, REPORT = (
    "surface", "finish_task", "hold", "hold_then_abort", "abort", "continue_if_capable",
    "report")
RESPONSES = (SURFACE, FINISH_TASK, HOLD, HOLD_THEN_ABORT, ABORT, CONTINUE_IF_CAPABLE, REPORT)
#: How strongly a response acts: the strongest of the active conditions' wins.
SEVERITY = {REPORT: 0, CONTINUE_IF_CAPABLE: 0, HOLD: 1, HOLD_THEN_ABORT: 1, FINISH_TASK: 2,
            ABORT: 3, SURFACE: 4}
#: The pure-wrench DOFs a mission may need: surge X, sway Y, heave Z [N], yaw N [N m].
NEED_DOFS = {"surge_N": 0, "sway_N": 1, "heave_N": 2, "yaw_Nm": 5}


@dataclass(frozen=True)
class ConditionSpec:
    """One condition's response: ``response`` (:data:`RESPONSES`); ``after_s``: a stream not
    heard for this long is stale (odometry, perception, the risk manager's heartbeat) [s];
    ``hold_s``: how long ``hold_then_abort`` holds [s]."""

    response: str
    after_s: float = 0.0
    hold_s: float = 0.0


@dataclass(frozen=True)
class HealthPolicy:
    """The mission file's ``health:`` section, checked.

    specs : condition -> ConditionSpec; battery_below_percent : the battery counts as low below
    this state of charge [%] (BatteryState.percentage x 100); battery_below_v : ... or below this
    voltage [V] (0: not judged by voltage); needs : the least pure wrench the mission needs from
    the thrusters in each way, per DOF name of :data:`NEED_DOFS` [N, N m].
    """

    specs: Mapping[str, ConditionSpec]
    battery_below_percent: float = 20.0
    battery_below_v: float = 0.0
    needs: Mapping[str, float] = field(default_factory=dict)

    def response(self, condition: str) -> str:
        return self.specs[condition].response


#: The responses of a mission file without a ``health:`` section (docs/health.md's table).
DEFAULT_SPECS: dict[str, ConditionSpec] = {
    LEAK: ConditionSpec(SURFACE),
    BATTERY_LOW: ConditionSpec(FINISH_TASK),
    ODOMETRY_STALE: ConditionSpec(HOLD_THEN_ABORT, after_s=1.0, hold_s=10.0),
    PERCEPTION_SILENT: ConditionSpec(HOLD_THEN_ABORT, after_s=2.0, hold_s=20.0),
    RISK_MANAGER_SILENT: ConditionSpec(HOLD, after_s=1.0),
    THRUSTER_LOST: ConditionSpec(CONTINUE_IF_CAPABLE),
}
DEFAULT_NEEDS = {"surge_N": 15.0, "sway_N": 10.0, "heave_N": 15.0, "yaw_Nm": 3.0}
DEFAULT_POLICY = HealthPolicy(specs=DEFAULT_SPECS, needs=DEFAULT_NEEDS)

_SPEC_FIELDS = ("response", "after_s", "hold_s")
_TOP = ("battery_below_percent", "battery_below_v", "needs", *CONDITIONS)


def _num(v: Any, where: str, low: float, high: float) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ConfigError(f"{where}: expected a number, got {v!r}")
    if not low <= v <= high:
        raise ConfigError(f"{where}: must be in [{low:g}, {high:g}], got {v:g}")
    return float(v)


def policy_from_dict(data: Any, where: str) -> HealthPolicy:
    """Check a ``health:`` section (None: the defaults); a ConfigError names the field."""
    if data is None:
        return DEFAULT_POLICY
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping of condition: {{response, ...}}")
    for key in data:
        if key not in _TOP:
            raise ConfigError(f"{where}: unknown field '{key}' (allowed: {', '.join(_TOP)})")
    specs = dict(DEFAULT_SPECS)
    for cond in CONDITIONS:
        if cond not in data:
            continue
        raw, w = data[cond], f"{where}.{cond}"
        if isinstance(raw, str):
            raw = {"response": raw}
        if not isinstance(raw, Mapping):
            raise ConfigError(f"{w}: expected a response or a mapping with 'response'")
        for key in raw:
            if key not in _SPEC_FIELDS:
                raise ConfigError(f"{w}: unknown field '{key}' (allowed: "
                                  f"{', '.join(_SPEC_FIELDS)})")
        base = DEFAULT_SPECS[cond]
        resp = raw.get("response", base.response)
        if resp not in RESPONSES:
            raise ConfigError(f"{w}.response: expected one of {', '.join(RESPONSES)}, "
                              f"got {resp!r}")
        if resp == CONTINUE_IF_CAPABLE and cond != THRUSTER_LOST:
            raise ConfigError(f"{w}.response: {CONTINUE_IF_CAPABLE} is for {THRUSTER_LOST} only")
        stale = cond in (ODOMETRY_STALE, PERCEPTION_SILENT, RISK_MANAGER_SILENT)
        if "after_s" in raw and not stale:
            raise ConfigError(f"{w}.after_s: only for {ODOMETRY_STALE}, {PERCEPTION_SILENT} and "
                              f"{RISK_MANAGER_SILENT}")
        after = _num(raw.get("after_s", base.after_s or 1.0), f"{w}.after_s", 0.05, 600.0) \
            if stale else 0.0
        hold = _num(raw.get("hold_s", base.hold_s or 10.0), f"{w}.hold_s", 0.0, 3600.0)
        specs[cond] = ConditionSpec(resp, after, hold)
    needs = dict(DEFAULT_NEEDS)
    raw_needs = data.get("needs")
    if raw_needs is not None:
        if not isinstance(raw_needs, Mapping):
            raise ConfigError(f"{where}.needs: expected a mapping of {', '.join(NEED_DOFS)}")
        for key, v in raw_needs.items():
            if key not in NEED_DOFS:
                raise ConfigError(f"{where}.needs: unknown field '{key}' (allowed: "
                                  f"{', '.join(NEED_DOFS)})")
            needs[key] = _num(v, f"{where}.needs.{key}", 0.0, 1000.0)
    return HealthPolicy(
        specs=specs,
        battery_below_percent=_num(data.get("battery_below_percent", 20.0),
                                   f"{where}.battery_below_percent", 0.0, 100.0),
        battery_below_v=_num(data.get("battery_below_v", 0.0), f"{where}.battery_below_v",
                             0.0, 100.0),
        needs=needs)


@dataclass(frozen=True)
class HealthInputs:
    """What the node knows of the vehicle's health at one tick.

    leak : the leak sensor says water (None: no sensor heard); battery_percent : state of charge
    [%] (None: unknown); battery_v : voltage [V] (None: unknown); odometry_age_s, perception_age_s,
    risk_age_s : how long since the newest odometry, perception frame, risk-manager heartbeat
    [s] (None: not watched); thruster_health : (m,) merged factors 0..1 (None: not known);
    reach : (6,) the largest pure wrench per DOF each way that the thrusters left attain, the
    smaller of the two ways [N, N m] (None: not known).
    """

    leak: bool | None = None
    battery_percent: float | None = None
    battery_v: float | None = None
    odometry_age_s: float | None = None
    perception_age_s: float | None = None
    risk_age_s: float | None = None
    thruster_health: Sequence[float] | None = None
    reach: Sequence[float] | None = None


def reach_of(tau_pos: np.ndarray, tau_neg: np.ndarray) -> np.ndarray:
    """(6,) the smaller of the two ways of :meth:`ThrustAllocator.max_wrench` per DOF."""
    return np.minimum(np.asarray(tau_pos, dtype=float), -np.asarray(tau_neg, dtype=float))


class HealthMonitor:
    """The active conditions of a :class:`HealthPolicy` from :class:`HealthInputs`.

    A leak and a low battery latch (a sensor that bounces does not call the vehicle back down);
    the stale streams and the thrusters clear when they are well again.
    """

    def __init__(self, policy: HealthPolicy = DEFAULT_POLICY) -> None:
        self.policy = policy
        self._latched: dict[str, str] = {}

    def assess(self, h: HealthInputs) -> dict[str, str]:
        """condition -> reason, for each active condition (in :data:`CONDITIONS` order)."""
        p = self.policy
        now: dict[str, str] = {}
        if h.leak:
            now[LEAK] = "water in the hull (leak sensor)"
        if h.battery_percent is not None and h.battery_percent < p.battery_below_percent:
            now[BATTERY_LOW] = (f"battery at {h.battery_percent:.0f} % "
                                f"(below {p.battery_below_percent:g} %)")
        elif h.battery_v is not None and p.battery_below_v > 0.0 and h.battery_v < p.battery_below_v:
            now[BATTERY_LOW] = f"battery at {h.battery_v:.2f} V (below {p.battery_below_v:g} V)"
        for cond, age, what in ((ODOMETRY_STALE, h.odometry_age_s, "odometry"),
                                (PERCEPTION_SILENT, h.perception_age_s, "perception"),
                                (RISK_MANAGER_SILENT, h.risk_age_s, "risk manager")):
            if age is not None and age > p.specs[cond].after_s:
                now[cond] = (f"no {what} for {age:.1f} s" if math.isfinite(age)
                             else f"no {what} yet")
        lost = self.thrusters_lost(h)
        if lost:
            now[THRUSTER_LOST] = lost
        for cond in (LEAK, BATTERY_LOW):
            if cond in now and cond not in self._latched:
                self._latched[cond] = now[cond]
            if cond in self._latched:
                now[cond] = self._latched[cond]
        return {c: now[c] for c in CONDITIONS if c in now}

    def thrusters_lost(self, h: HealthInputs) -> str:
        """'' when every thruster is well (or nothing is known); else which are lost and, when
        the reach is known, whether the mission's needs are met (:meth:`capable`)."""
        if h.thruster_health is None:
            return ""
        f = np.asarray(h.thruster_health, dtype=float)
        bad = [j for j in range(f.size) if f[j] < 1.0]
        if not bad:
            return ""
        parts = [f"thruster {j} " + ("failed" if f[j] == 0.0 else f"at {100 * f[j]:.0f} %")
                 for j in bad]
        short = self.short_of(h)
        tail = ("; the thrusters left reach the mission's needs" if not short else
                "; short of the mission's needs: " + ", ".join(short))
        return ", ".join(parts) + (tail if h.reach is not None else "")

    def short_of(self, h: HealthInputs) -> list[str]:
        """The needs the thrusters left do not reach (``surge_N 9.8 < 15``), [] if all or
        unknown."""
        if h.reach is None:
            return []
        r = np.asarray(h.reach, dtype=float)
        return [f"{k} {r[NEED_DOFS[k]]:.1f} < {v:g}" for k, v in self.policy.needs.items()
                if r[NEED_DOFS[k]] < v]

    def response(self, cond: str, h: HealthInputs) -> str:
        """The response to ``cond`` now (``continue_if_capable`` resolved: report or surface)."""
        r = self.policy.response(cond)
        if r == CONTINUE_IF_CAPABLE:
            return SURFACE if self.short_of(h) else REPORT
        return r


__all__ = ["CONDITIONS", "RESPONSES", "ConditionSpec", "HealthInputs", "HealthMonitor",
           "HealthPolicy", "DEFAULT_POLICY", "policy_from_dict", "reach_of"]
