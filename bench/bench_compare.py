"""Side by side: the in-process loops of two checkouts of this repository, in interleaved rounds.

Run:  .venv/bin/python bench/bench_compare.py TREE [TREE ...] [--rounds N] [--mission]
      .venv/bin/python bench/bench_compare.py TREE [TREE ...] --core [--rounds N] [--calls N]

Each TREE is a directory holding a checkout (for instance ``git worktree add --detach
/tmp/loop-old 0287adc``); the first is the reference, and this checkout is added last unless
given. Every round runs one child process per tree, in alternating order, with PYTHONPATH pointing at that tree; each child
prints the real-time factor of the closed loop on path A (best of ``--runs`` after a warm-up),
the median of the control cycle of ``bench_core.py`` as that tree defines it, and, where the
tree has one, the real-time factor of the in-process mission loop on ``mission_heads``. On a
shared machine the absolute numbers move from minute to minute; the ratio within a round is
what compares, and the CPU time of the child (``process_time``, printed beside the wall time)
moves less with the load than the wall time does. ``--core`` instead runs each tree's own
``bench/bench_core.py`` once per round (same interleaving) and prints its rows side by side:
the median over the rounds of each row's median, and of the closed loops' real-time factors.
Prints numbers; asserts nothing.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

CHILD = r'''
import json, sys, time
import numpy as np
runs, calls, mission = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3] == "1"
from vortex_control.vehicle import load_vehicle
from vortex_sim.closed_loop import build_path, run_closed_loop
from vortex_sim.scenario import load_scenario
vehicle = load_vehicle()
sc = load_scenario("path_a")
out = {}
run_closed_loop(sc, vehicle)                               # warm-up (imports, caches)
rtf, cpu = [], []
for _ in range(runs):
    t0, c0 = time.perf_counter(), time.process_time()
    r = run_closed_loop(sc, vehicle)
    rtf.append(r.t[-1] / (time.perf_counter() - t0))
    cpu.append(r.t[-1] / (time.process_time() - c0))
out["closed_loop_rtf"] = max(rtf)
out["closed_loop_cpu_rtf"] = max(cpu)

# the control cycle of bench_core.py, as each tree's bench_core defines it
from vortex_control.allocation import ThrustAllocator
from vortex_control.backstepping import BacksteppingController
from vortex_guidance.guidance import ManeuveringGuidance
from vortex_guidance.speed import SpeedAssignment
rng = np.random.default_rng(1)
tn = sc.tuning
path = build_path(sc.waypoints, tn.lam)
guidance = ManeuveringGuidance(path, SpeedAssignment(tn.speed, path), 0.02)
ctl = BacksteppingController(vehicle.M3, vehicle.D3, tn.gains)
etas = [np.array([rng.uniform(0, 20), rng.uniform(-1, 3), rng.uniform(-1, 1)]) for _ in range(calls)]
nus = [rng.normal(scale=0.2, size=3) for _ in range(calls)]
if not hasattr(ThrustAllocator, "from_settings"):          # before priorities and the detector
    alloc = ThrustAllocator.from_params(vehicle.thrusters)
    extra = None
else:
    from vortex_control.failure_detector import FailureDetector
    alloc = ThrustAllocator.from_settings(vehicle.thrusters, tn.allocation)
    detector = FailureDetector(vehicle)
    clock = iter(range(10 ** 9))
    def extra(eta, nu):
        detector.update(next(clock) * 0.02, np.concatenate([eta[:2], [1.0, 0.0, 0.0], eta[2:]]),
                        np.concatenate([nu[:2], [0.0, 0.0, 0.0], nu[2:]]))
        detector.command(np.full(8, 3.0))
def cycle(eta, nu):
    guidance.s = 1.3
    g = guidance.reference(eta)
    o = ctl.compute(eta, nu, g.ref)
    tau = np.array([o.tau[0], o.tau[1], 5.0, 0.0, 0.0, o.tau[2]])
    a = alloc.allocate(tau)
    if extra is not None:
        extra(eta, nu)
    ctl.integrate(o, 0.02)
    guidance.advance(g, 0.02)
    return a
us = []
c0 = time.process_time()
for e, v in zip(etas, nus):
    t0 = time.perf_counter_ns()
    cycle(e, v)
    us.append((time.perf_counter_ns() - t0) / 1e3)
out["cycle_us"] = float(np.median(us))
out["cycle_cpu_us"] = 1e6 * (time.process_time() - c0) / calls

if mission:
    try:
        from vortex_sim.mission_loop import run_mission_loop
    except ImportError:
        pass
    else:
        ms = load_scenario("mission_heads")
        t0, c0 = time.perf_counter(), time.process_time()
        res = run_mission_loop(ms, vehicle)
        out["mission_rtf"] = res.t[-1] / (time.perf_counter() - t0)
        out["mission_cpu_rtf"] = res.t[-1] / (time.process_time() - c0)
        out["mission_outcome"] = res.outcome
print(json.dumps(out))
'''


def measure(tree: Path, runs: int, calls: int, mission: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    p = subprocess.run([sys.executable, "-c", CHILD, str(runs), str(calls), "1" if mission else "0"],
                       cwd=tree, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{tree}: the measurement failed:\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def core_rows(tree: Path, calls: int) -> dict[str, float]:
    """The medians [us] of the rows of ``tree``'s bench_core.py, and its closed loops' real-time
    factors (rows ``closed loop NAME [x]``)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    p = subprocess.run([sys.executable, str(tree / "bench" / "bench_core.py"), "--calls", str(calls)],
                       cwd=tree, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{tree}: bench_core.py failed:\n{p.stderr}")
    rows: dict[str, float] = {}
    for line in p.stdout.splitlines():
        if line.startswith("closed loop ") and "real time" in line:
            name, rest = line.split(":", 1)
            rows[f"{name} [x real time]"] = float(rest.split("=")[1].split("x")[0])
        elif len(line) > 52 and not line.startswith("per call"):
            try:
                rows[line[:42].strip()] = float(line[42:52])
            except ValueError:
                pass
    return rows


def compare_cores(trees: list[Path], names: list[str], rounds: int, calls: int) -> None:
    """bench_core.py of each tree, interleaved rounds, the rows side by side."""
    res: dict[str, list[dict[str, float]]] = {k: [] for k in names}
    for i in range(rounds):
        for k in (names if i % 2 == 0 else names[::-1]):
            res[k].append(core_rows(trees[names.index(k)], calls))
        print(f"round {i + 1} done", flush=True)
    order: list[str] = []
    for k in names:
        for r in res[k]:
            order += [name for name in r if name not in order]
    width = max(len(n) for n in order)
    print(f"{'median over the rounds [us]':<{width}}" + "".join(f"{k:>10}" for k in names))
    for name in order:
        cells = []
        for k in names:
            v = [r[name] for r in res[k] if name in r]
            cells.append(f"{np.median(v):>10.1f}" if v else f"{'-':>10}")
        print(f"{name:<{width}}" + "".join(cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("trees", type=Path, nargs="+",
                    help="checkouts to compare, the first the reference (e.g. a worktree of "
                         "0287adc); this checkout is added last unless given")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--runs", type=int, default=3, help="closed-loop runs per child (best counts)")
    ap.add_argument("--calls", type=int, default=3000, help="control cycles per child")
    ap.add_argument("--mission", action="store_true", help="also the mission loop (mission_heads)")
    ap.add_argument("--core", action="store_true",
                    help="each tree's bench_core.py instead, its rows side by side")
    args = ap.parse_args()
    here = Path(__file__).resolve().parents[1]
    trees = [t.resolve() for t in args.trees]
    if here not in trees:
        trees.append(here)
    names = [chr(ord("A") + i) for i in range(len(trees))]
    for k, v in zip(names, trees):
        print(f"{k}: {v}")
    if args.core:
        compare_cores(trees, names, args.rounds, args.calls)
        return
    res: dict[str, list[dict]] = {k: [] for k in names}
    for i in range(args.rounds):
        order = names if i % 2 == 0 else names[::-1]
        for k in order:
            res[k].append(measure(trees[names.index(k)], args.runs, args.calls, args.mission))
        line = []
        for k in names:
            m = res[k][-1]
            s = f"{k} loop {m['closed_loop_rtf']:5.1f}x cycle {m['cycle_us']:5.1f} us"
            if "mission_rtf" in m:
                s += f" mission {m['mission_rtf']:4.1f}x"
            line.append(s)
        print(f"round {i + 1}: " + " | ".join(line), flush=True)
    a = names[0]
    for k in names:
        loop = [m["closed_loop_rtf"] for m in res[k]]
        cyc = [m["cycle_us"] for m in res[k]]
        s = (f"{k}: closed loop path A {min(loop):.0f}-{max(loop):.0f}x (median {np.median(loop):.0f}x), "
             f"control cycle {min(cyc):.0f}-{max(cyc):.0f} us (median {np.median(cyc):.0f} us)")
        mis = [m["mission_rtf"] for m in res[k] if "mission_rtf" in m]
        if mis:
            s += (f", mission loop {min(mis):.1f}-{max(mis):.1f}x (median {np.median(mis):.1f}x, "
                  f"{res[k][-1]['mission_outcome']})")
        print(s)
        cl = [m["closed_loop_cpu_rtf"] for m in res[k]]
        cc = [m["cycle_cpu_us"] for m in res[k]]
        s = (f"   by CPU time: closed loop {min(cl):.0f}-{max(cl):.0f}x (median {np.median(cl):.0f}x), "
             f"control cycle mean {min(cc):.0f}-{max(cc):.0f} us (median {np.median(cc):.0f} us)")
        mc = [m["mission_cpu_rtf"] for m in res[k] if "mission_cpu_rtf" in m]
        if mc:
            s += f", mission loop {min(mc):.1f}-{max(mc):.1f}x (median {np.median(mc):.1f}x)"
        print(s)
        if k != a:
            rl = [b["closed_loop_rtf"] / o["closed_loop_rtf"] for o, b in zip(res[a], res[k])]
            rc = [b["cycle_us"] / o["cycle_us"] for o, b in zip(res[a], res[k])]
            print(f"   {k}/{a} per round: loop speed {min(rl):.2f}-{max(rl):.2f} "
                  f"(median {np.median(rl):.2f}), cycle time {min(rc):.2f}-{max(rc):.2f} "
                  f"(median {np.median(rc):.2f})")
            rl = [b["closed_loop_cpu_rtf"] / o["closed_loop_cpu_rtf"] for o, b in zip(res[a], res[k])]
            print(f"   {k}/{a} per round, by CPU time: loop speed {min(rl):.2f}-{max(rl):.2f} "
                  f"(median {np.median(rl):.2f})")
        if k not in (a, names[1]) and all("mission_rtf" in m for m in res[names[1]] + res[k]):
            rm = [b["mission_rtf"] / o["mission_rtf"] for o, b in zip(res[names[1]], res[k])]
            rc = [b["mission_cpu_rtf"] / o["mission_cpu_rtf"] for o, b in zip(res[names[1]], res[k])]
            print(f"   {k}/{names[1]} per round: mission loop speed {min(rm):.2f}-{max(rm):.2f} "
                  f"(median {np.median(rm):.2f}); by CPU time {min(rc):.2f}-{max(rc):.2f} "
                  f"(median {np.median(rc):.2f})")


if __name__ == "__main__":
    main()
