"""Benchmark of the ROS 2 graph: SIL real-time factor in lockstep (separate processes and
composed), odometry -> thruster-command latency across the node chain in real time, and
messages the recorder lost.

Also: messages delivered per step, the CPU each node's process spends per lockstep step, and
the CPU share of the robot's chain (guidance, controller, allocator) in real time at 50 Hz,
from the CPU times the nodes write into their stats; and the time of a fixed pure-Python loop,
so that figures taken on a busier (shared) machine can be told apart.

Run:  .venv/bin/python bench/bench_sil.py [--runs N] [--scenario path_a] [--real-time-s 20]
Prints numbers; asserts nothing. ROS_DOMAIN_ID and loopback discovery are set as vortex-sil
sets them.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

from vortex_sim.scenario import load_scenario
from vortex_sim.sil import run_sil
from vortex_sim.sil_summary import chain_latency_us, recorder_losses


def one(scenario, *, composed: bool, real_time: bool = False, duration: float | None = None):
    import tempfile
    from pathlib import Path
    run_dir = Path(tempfile.mkdtemp(prefix="vortex-bench-"))
    t0 = time.monotonic()
    r = run_sil(scenario, bag=run_dir / "bench.mcap", composed=composed, real_time=real_time,
                duration=duration, run_dir=run_dir)
    wall = time.monotonic() - t0
    if r.exit_code:
        sys.exit(f"run failed: {r.reason}")
    sim = r.stats["simulator"]
    losses = recorder_losses(r)
    lost = sum(max(p - n, 0) for p, n in losses.values())
    total = sum(n for _, n in losses.values())
    sim["chain_latency_us"] = chain_latency_us(r)
    return sim, wall, lost, total, r.stats


#: The nodes of the robot's control chain, whose CPU share matters on the Odroid.
CHAIN_NODES = ("guidance", "controller", "thrust_allocator")


def cpu_per_node(stats: dict) -> dict[str, tuple[float, float]]:
    """node -> (CPU of its process over the run, CPU since its first input) [s]."""
    return {n: (st.get("process_cpu_s") or 0.0, st.get("process_cpu_since_first_input_s") or 0.0)
            for n, st in sorted(stats.items()) if "process_cpu_s" in st}


def calibration_s() -> float:
    """Best of three of a fixed pure-Python loop [s]: the machine's speed at the moment (a VM
    shared with other work runs it 1.5x slower at times)."""
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        s = 0
        for i in range(10_000_000):
            s += i
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="runs per mode (default 3)")
    ap.add_argument("--scenario", default="path_a")
    ap.add_argument("--real-time-s", type=float, default=20.0,
                    help="sim seconds of the real-time latency run (default 20)")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    sc = load_scenario(args.scenario)
    print(f"scenario {sc.name}; {os.cpu_count()} cores; {args.runs} runs per mode; machine "
          f"speed: {calibration_s():.2f} s for a pure-Python loop of 1e7 additions\n")
    print(f"{'lockstep mode':<24}{'RTF median':>11}{'min':>8}{'max':>8}{'steps/s':>9}"
          f"{'wall/run':>10}{'lost':>7}{'recorded':>10}")
    per_step: list[dict[str, float]] = []
    deliveries: list[float] = []
    for composed in (False, True):
        rtf, walls, lost, total, steps = [], [], 0, 0, []
        for _ in range(args.runs):
            sim, wall, l, n, stats = one(sc, composed=composed)
            if not composed:
                per_step.append({k: v[1] / sim["steps"] * 1e6
                                 for k, v in cpu_per_node(stats).items()})
                deliveries.append(sum(sum(st.get("received", {}).values())
                                      for st in stats.values()) / sim["steps"])
            rtf.append(sim["real_time_factor"])
            steps.append(sim["steps"] / sim["wall_time_s"])
            walls.append(wall)
            lost += l
            total += n
        name = "composed (1 process)" if composed else "processes (7)"
        print(f"{name:<24}{statistics.median(rtf):>10.1f}x{min(rtf):>7.1f}x{max(rtf):>7.1f}x"
              f"{statistics.median(steps):>9.0f}{statistics.median(walls):>9.1f}s{lost:>7}"
              f"{total:>10}")
    print("\n(RTF: simulated time / wall time of the stepping; wall/run adds start-up, "
          "shut-down and reading the bag)")
    print(f"\nmessages delivered per lockstep step (every subscription of every node, the "
          f"recorder's included): {statistics.median(deliveries):.2f}")
    print("\nCPU per lockstep step, processes, since each node's first input (median of the "
          "runs) [us]:")
    nodes = sorted(per_step[0])
    print("  " + "  ".join(f"{n:>16}" for n in nodes) + f"{'all':>10}")
    med = {n: statistics.median(d[n] for d in per_step) for n in nodes}
    print("  " + "  ".join(f"{med[n]:>16.0f}" for n in nodes) + f"{sum(med.values()):>10.0f}")
    sim, wall, lost, total, stats = one(sc, composed=False, real_time=True,
                                        duration=args.real_time_s)
    print(f"\nreal time, processes, {args.real_time_s:g} s of sim time; recorder lost {lost} of "
          f"{total}")
    for name, lat in (("odometry -> thruster command (sim publishes -> allocator publishes)",
                       sim["chain_latency_us"]),
                      ("round trip (sim publishes -> sim receives the forces)", sim["latency_us"])):
        print(f"  {name:<70} median {lat['median']:6.0f} us  p99 {lat['p99']:6.0f} us  "
              f"max {lat['max']:6.0f} us  ({lat['n']} steps)")
    cpu = cpu_per_node(stats)
    span = sim["sim_time_s"]
    print(f"\nCPU share of one core in real time at 50 Hz ({span:.1f} s; 'with start-up': the "
          "process's whole CPU time over the same span):")
    for n in CHAIN_NODES:
        if n in cpu:
            print(f"  {n:<18} {100 * cpu[n][1] / span:5.1f} %   with start-up "
                  f"{100 * cpu[n][0] / span:5.1f} %")
    chain = [cpu[n] for n in CHAIN_NODES if n in cpu]
    print(f"  {'together':<18} {100 * sum(c[1] for c in chain) / span:5.1f} %   with start-up "
          f"{100 * sum(c[0] for c in chain) / span:5.1f} %")
    print(f"\nmachine speed at the end: {calibration_s():.2f} s for the same loop")


if __name__ == "__main__":
    main()
