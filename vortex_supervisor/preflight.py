"""The checks of vortex-preflight, judged from what was heard, with no node or graph needed:
which nodes a graph must have, whether the params files are accepted, whether a stream came at
its rate and fresh, each one line of the checklist (:class:`Result`). They read the contract's
topics and the graph's node table (vortex_msgs_py), so they are not a ROS-free core. The probe
on the live graph and the command line are in :mod:`.preflight_cli`."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from vortex_common.config import load_yaml
from vortex_msgs_py import contract as C
from vortex_msgs_py.graph import NODES, NODES_BY_NAME, ROUTE, SUPERVISOR
from vortex_msgs_py.parameters import check_params_file_syntax, check_params_files

PROG = "vortex-preflight"
#: Exit code when a check failed.
EXIT_FAILED = 1
#: The control chain every graph has.
CHAIN = ("path_generator", "guidance", "controller", "thrust_allocator")


@dataclass(frozen=True)
class Result:
    """One line of the checklist."""

    name: str
    ok: bool
    detail: str

    def line(self) -> str:
        return f"[{'PASS' if self.ok else 'FAIL'}] {self.name}: {self.detail}"


@dataclass(frozen=True)
class Stream:
    """A topic that must come at ``min_rate_hz`` (wall time) with stamps no older than
    ``max_age_s`` (of the graph's clock)."""

    topic: C.Topic
    min_rate_hz: float
    max_age_s: float


def expected_nodes(present: set[str], dry_run: bool) -> list[str]:
    """The nodes a graph must have: the robot launch's (the vehicle: ``thruster_interface`` and
    the supervisor); in SIL the chain, the simulator, and the supervisor if any of it is there
    (a mission) or else the waypoint source (a fixed route), and perception with a mission."""
    if not dry_run:
        return [n.name for n in NODES if n.robot]
    mission = bool(present & set(SUPERVISOR))
    return [*CHAIN, "simulator", *(SUPERVISOR if mission else ROUTE),
            *(("perception",) if mission else ())]


def check_nodes(expected: Sequence[str], present: set[str]) -> list[Result]:
    return [Result(f"node {n}", n in present, "alive" if n in present else
                   "missing from the graph") for n in expected]


def check_params(files: Sequence[str], nodes: Sequence[str], namespace: str) -> list[Result]:
    """Each params file as the nodes check it at start (names, types, ranges, per section)."""
    out = []
    for f in files:
        try:
            data = load_yaml(f)
            check_params_file_syntax(f, data)
            for name in nodes:
                spec = NODES_BY_NAME[name]
                fqn = namespace.rstrip("/") + "/" + name
                check_params_files([(f, data)], fqn, getattr(spec.node_class(), "PARAMS", ()))
        except ValueError as exc:
            out.append(Result(f"params {f}", False, str(exc).splitlines()[0]))
            continue
        out.append(Result(f"params {f}", True, f"accepted by {len(nodes)} nodes"))
    return out


def check_stream(s: Stream, heard_wall: Sequence[float], last_stamp_ns: int | None,
                 clock_ns: int | None, now_wall: float, window_s: float) -> Result:
    """Rate over the window (wall), silence at its end, and the newest stamp's age against the
    graph's clock (``clock_ns``: the node clock, sim time in SIL; None: not judged)."""
    name = f"topic {s.topic.name}"
    if not heard_wall:
        return Result(name, False, f"no message in {window_s:g} s")
    silent = now_wall - heard_wall[-1]
    rate = (len(heard_wall) - 1) / max(heard_wall[-1] - heard_wall[0], 1e-9) \
        if len(heard_wall) > 1 else 0.0
    if silent > max(0.5, 3.0 / s.min_rate_hz):
        return Result(name, False, f"stale: no message for {silent:.1f} s")
    if rate < s.min_rate_hz:
        return Result(name, False, f"{rate:.1f} Hz, below {s.min_rate_hz:g} Hz")
    if clock_ns is not None and last_stamp_ns is not None:
        age = (clock_ns - last_stamp_ns) / 1e9
        if abs(age) > s.max_age_s:
            return Result(name, False, f"stale: the newest stamp is {age:.2f} s "
                          f"{'old' if age > 0 else 'ahead'} (limit {s.max_age_s:g} s)")
    return Result(name, True, f"{rate:.0f} Hz, fresh")


def streams(nodes: Sequence[str]) -> list[Stream]:
    """What must flow: odometry and the guidance's reference at the control rate (50 Hz), and
    with perception running its obstacles at camera rate (10 Hz)."""
    out = [Stream(C.ODOMETRY, 40.0, 0.5), Stream(C.REFERENCE, 40.0, 0.5)]
    if "perception" in nodes:
        out.append(Stream(C.PERCEPTION_OBSTACLES, 5.0, 1.0))
    return out
