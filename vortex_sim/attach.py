"""The SIL's bookkeeping, attached to the graph's nodes from outside: the stats file each node
writes at exit (``$VORTEX_STATS_DIR/<node>.json``: its counters, read by vortex-sil's checks and
summary), the CPU time of its process (the benchmarks), and for the lockstep participants the
rounds (:func:`vortex_sim.lockstep.member_class`).

vortex-sil starts every node as ``python -m vortex_sim.attach <executable> [<round_ns>]
--ros-args ...`` (:func:`main`) and wraps the classes of a composed run with :func:`sil_class`;
the nodes' own files know nothing of it, and a node started by its console script (the robot)
has none of it.
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from .lockstep import member_class

#: Environment variable naming the folder of the stats files (vortex-sil: the run directory's).
STATS_DIR_VAR = "VORTEX_STATS_DIR"


class SilStats:
    """Mixin of a node class (made by :func:`sil_class`): adds to the node's :meth:`stats` the
    CPU time its process has used so far, user + system [s] (``process_cpu_s``: the node's own
    when it runs alone in its process, the whole process's when composed), and the part of it
    since the node's first input arrived (``process_cpu_since_first_input_s``: without the
    start-up)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._cpu_first_input_s: float | None = None    # process CPU at the first input [s]
        super().__init__(*args, **kwargs)

    def subscribe(self, t, callback, **kwargs):
        def first_input(msg: Any) -> None:
            if self._cpu_first_input_s is None:
                self._cpu_first_input_s = time.process_time()
            callback(msg)
        return super().subscribe(t, first_input, **kwargs)

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        cpu = time.process_time()
        out["process_cpu_s"] = round(cpu, 4)
        out["process_cpu_since_first_input_s"] = (
            None if self._cpu_first_input_s is None else round(cpu - self._cpu_first_input_s, 4))
        return out


def sil_class(cls: type, name: str, round_ns: int = 0) -> type:
    """``cls`` (a node class) with the SIL's bookkeeping, and with ``round_ns`` > 0 taking part
    in the lockstep rounds as participant ``name``."""
    sil = type(f"Sil{cls.__name__}", (SilStats, cls), {})
    return member_class(sil, name, round_ns) if round_ns else sil


def write_stats(node: Any, directory: str | Path | None = None) -> None:
    """Write ``node.stats()`` to ``<directory>/<node>.json``, by default ``$VORTEX_STATS_DIR``'s
    (nothing without either)."""
    d = directory if directory is not None else os.environ.get(STATS_DIR_VAR)
    if d:
        path = Path(d) / f"{node.get_name()}.json"
        path.write_text(json.dumps(node.stats(), indent=1))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m vortex_sim.attach <executable> [<round_ns>] --ros-args ...``: the node of
    console script ``<executable>`` with the SIL's bookkeeping (and as a lockstep participant
    with the round period ``<round_ns>``): what vortex-sil starts."""
    from vortex_msgs_py.graph import NODES
    from vortex_msgs_py.runtime import run_node
    argv = list(sys.argv if argv is None else argv)
    if len(argv) < 2:
        print("usage: python -m vortex_sim.attach <executable> [<round_ns>] [--ros-args ...]",
              file=sys.stderr)
        return 2
    executable, rest = argv[1], argv[2:]
    round_ns = int(rest.pop(0)) if rest and rest[0].isdigit() else 0
    spec = next((n for n in NODES if n.executable == executable), None)
    if spec is None:
        print(f"vortex_sim.attach: error: no node has the executable '{executable}'",
              file=sys.stderr)
        return 2
    cls = sil_class(spec.node_class(), spec.name, round_ns)
    return run_node(cls, executable, [executable, *rest], on_exit=write_stats)


if __name__ == "__main__":
    sys.exit(main())
