"""Thruster failures injected at run time from a scenario (``thruster_faults:``): their checked
form, and the schedule that fires them at the same step in the in-process loop and the simulator
node (no ROS)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np

from vortex_common.config import ConfigError, as_float

#: What a failed thruster does: ``dead`` produces no force (its force decays with the thruster
#: lag), ``stuck`` holds one force whatever it is commanded (``value`` [N], default: the force it
#: had when it stuck), ``derated`` produces the commanded force only up to ``factor`` times its
#: force limits (both bounds scaled, as a current limit does).
FAULT_KINDS = ("dead", "stuck", "derated")
FAULT_FIELDS = ("index", "at_s", "kind", "factor", "value", "reported")

NS = 1_000_000_000


@dataclass(frozen=True)
class ThrusterFault:
    """One failure of one thruster.

    index : int            thruster (column of T)
    at_s : float           sim time it happens [s]; it acts from the first step at or after it
    kind : str             one of :data:`FAULT_KINDS`
    factor : float         derated: the fraction of the force limits left, in (0, 1)
    value : float or None  stuck: the force it holds [N]; None: the one it had
    reported : bool        whether the vehicle reports it on /thrusters/health (the simulator
                           does, at at_s); an unreported one is for the failure detector to find
    """

    index: int
    at_s: float
    kind: str
    factor: float = 1.0
    value: float | None = None
    reported: bool = True

    @property
    def at_ns(self) -> int:
        return int(round(self.at_s * NS))

    @property
    def health(self) -> float:
        """The factor a report of this fault carries: 0 for dead and stuck (not usable),
        ``factor`` for derated."""
        return self.factor if self.kind == "derated" else 0.0


def faults_from_list(data: Any, source: str) -> tuple[ThrusterFault, ...]:
    """Check the ``thruster_faults`` list of a scenario; a ConfigError names the entry and field."""
    if data is None:
        return ()
    if not isinstance(data, list):
        raise ConfigError(f"{source}: thruster_faults: expected a list of "
                          "{index, at_s, kind, ...} entries")
    out = []
    for i, entry in enumerate(data):
        where = f"{source}: thruster_faults[{i}]"
        if not isinstance(entry, Mapping):
            raise ConfigError(f"{where}: expected a mapping with index, at_s and kind")
        for key in entry:
            if key not in FAULT_FIELDS:
                raise ConfigError(f"{where}: unknown field '{key}' (allowed: "
                                  f"{', '.join(FAULT_FIELDS)})")
        for key in ("index", "at_s", "kind"):
            if key not in entry:
                raise ConfigError(f"{where}: missing field '{key}'")
        index = entry["index"]
        if isinstance(index, bool) or not isinstance(index, int) or index < 0:
            raise ConfigError(f"{where}.index: expected a thruster index >= 0, got {index!r}")
        at_s = as_float(entry["at_s"], f"{where}.at_s", low=0.0)
        kind = entry["kind"]
        if kind not in FAULT_KINDS:
            raise ConfigError(f"{where}.kind: expected one of {', '.join(FAULT_KINDS)}, "
                              f"got {kind!r}")
        factor, value = 1.0, None
        if kind == "derated":
            if "factor" not in entry:
                raise ConfigError(f"{where}: a derated thruster needs 'factor' (0 < factor < 1)")
            factor = as_float(entry["factor"], f"{where}.factor", low=0.0, low_open=True)
            if factor >= 1.0:
                raise ConfigError(f"{where}.factor: must be < 1 (1 is a healthy thruster), "
                                  f"got {factor}")
        elif "factor" in entry:
            raise ConfigError(f"{where}.factor: only for kind derated")
        if kind == "stuck" and entry.get("value") is not None:
            value = as_float(entry["value"], f"{where}.value")
        elif kind != "stuck" and "value" in entry:
            raise ConfigError(f"{where}.value: only for kind stuck")
        reported = entry.get("reported", True)
        if not isinstance(reported, bool):
            raise ConfigError(f"{where}.reported: expected true or false, got {reported!r}")
        out.append(ThrusterFault(index, at_s, kind, factor, value, reported))
    return tuple(out)


class FaultSchedule:
    """Fires the faults of a run at their steps and keeps what the vehicle has reported.

    Parameters
    ----------
    faults : the scenario's faults; m : number of thrusters (indices are checked against it).
    """

    def __init__(self, faults: Iterable[ThrusterFault], m: int, source: str = "scenario") -> None:
        faults = tuple(faults)
        for i, f in enumerate(faults):
            if not 0 <= f.index < m:
                raise ConfigError(f"{source}: thruster_faults[{i}].index: thruster {f.index} is "
                                  f"out of range 0..{m - 1}")
        self.faults = tuple(sorted(faults, key=lambda f: f.at_ns))      # stable: file order
        self._next = 0
        self.reported = np.ones(m)       # health factors the vehicle has reported so far

    def due(self, t_ns: int) -> list[ThrusterFault]:
        """The faults that happen at the step of sim time ``t_ns`` (at_s <= t, not yet fired),
        in time order; the reported ones update :attr:`reported`."""
        out = []
        while self._next < len(self.faults) and self.faults[self._next].at_ns <= t_ns:
            f = self.faults[self._next]
            self._next += 1
            out.append(f)
            if f.reported:
                self.reported[f.index] = f.health
        return out

    @staticmethod
    def apply(fault: ThrusterFault, model: Any) -> None:
        """Make ``model`` (a :class:`~vortex_sim.model.VehicleModel`) fail as ``fault`` says."""
        j = fault.index
        if fault.kind == "dead":
            model.set_thruster_fault(j, limit=0.0)
        elif fault.kind == "derated":
            model.set_thruster_fault(j, limit=fault.factor)
        else:
            v = fault.value if fault.value is not None else float(model.x[12 + j])
            model.set_thruster_fault(j, stuck=v)


def describe(fault: ThrusterFault) -> str:
    """One line for logs: ``thruster 3 dead at 20.00 s (reported)``."""
    what = {"dead": "dead", "derated": f"derated to {100 * fault.factor:.0f} %",
            "stuck": "stuck" + (f" at {fault.value:g} N" if fault.value is not None else "")}
    return (f"thruster {fault.index} {what[fault.kind]} at {fault.at_s:.2f} s "
            f"({'reported' if fault.reported else 'not reported'})")


def sim_time_ns(k: int, dt: float) -> int:
    """Sim time [ns] of step k of period dt [s], as the simulator node counts it."""
    return k * int(round(dt * NS))

