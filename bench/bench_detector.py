"""How fast and how reliably the failure detector finds a thruster failure nobody reported, over many
random runs of the in-process loop (the cores the nodes run).

Run:  .venv/bin/python bench/bench_detector.py [--runs N] [--jobs J] [--seed S]
Prints numbers; asserts nothing.

Each run: random waypoints (5 legs of 4-8 m, turns up to 90 deg), speed 0.2-0.5 m/s, lambda
0.35-1.0, model error alpha in [-0.5, 0.5] (7.1), a constant current-like bias up to 2 N / 0.3 N m
and, in half of the runs, a slowly varying one up to 1.5 N (period 20-80 s). Then:

- healthy, detector in the loop: any detection is a false alarm;
- one thruster (any of the eight) fails unreported at 10-30 s, dead (70 %) or stuck where it was
  (30 %): the time to the first detection, and whether it named the right thruster;
- the same two runs replayed through the detector with white odometry velocity noise of the
  configured size (0.005 m/s, 0.002 rad/s) added (the loop without detection, so up to the first
  alarm it is exactly what the detector would see), three noise draws each.

A failure only shows while the thruster is commanded something else than it makes: one not found
whose RMS mismatch between command and actual force after the failure (in the loop without
detection) stays below the detector's min_force is "harmless", not missed: a dead vertical
thruster at constant depth (commanded ~0 N), a thruster stuck near what it is commanded.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from vortex_control.failure_detector import DetectorParams, FailureDetector
from vortex_control.vehicle import load_vehicle
from vortex_sim.closed_loop import run_closed_loop
from vortex_sim.faults import ThrusterFault
from vortex_sim.scenario import load_scenario

NOISE = (0.005, 0.002)


def random_scenario(rng):
    base = load_scenario("path_a")
    wp, heading = [np.zeros(2)], 0.0
    for _ in range(5):
        heading += math.radians(rng.uniform(-90.0, 90.0))
        wp.append(wp[-1] + rng.uniform(4.0, 8.0) * np.array([math.cos(heading),
                                                             math.sin(heading)]))
    wp = np.array(wp)
    u_max = float(rng.uniform(0.2, 0.5))
    sc = base.replace_tuning(guidance={"u_max": u_max, "mu": 0.02},
                             path_generator={"lambda": float(rng.uniform(0.35, 1.0))})
    bias = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-1, 1, 1), [0.0, 0.0],
                           rng.uniform(-0.3, 0.3, 1)])
    slow = np.zeros(6)
    period = 0.0
    if rng.uniform() < 0.5:
        slow = np.concatenate([rng.uniform(-1.5, 1.5, 2), [0.0, 0.0, 0.0],
                               rng.uniform(-0.2, 0.2, 1)])
        period = float(rng.uniform(20.0, 80.0))
    length = float(np.linalg.norm(np.diff(wp, axis=0), axis=1).sum())
    return dataclasses.replace(sc, waypoints=wp, eta0=np.array([0, 0, 0.8, 0, 0, 0.0]),
                               alpha=float(rng.uniform(-0.5, 0.5)), bias=bias, bias_slow=slow,
                               bias_period=period, duration=length / u_max * 2.0 + 60.0,
                               settle=5.0)


def replay(vehicle, r, noise, seed):
    """The detector on a recorded run with odometry noise: (t, thruster) of the first alarm."""
    rng = np.random.default_rng(seed)
    det = FailureDetector(vehicle, DetectorParams())
    sig = np.repeat(np.array(noise), 3)
    for k in range(len(r.t)):
        found = det.update(float(r.t[k]), r.eta[k], r.nu[k] + rng.normal(size=6) * sig)
        if found:
            return float(r.t[k]), found[0]
        det.command(r.f_cmd[k])
    return None


def one(seed):
    vehicle = load_vehicle()
    rng = np.random.default_rng(seed)
    sc = random_scenario(rng)
    j = int(rng.integers(0, 8))
    at = float(rng.uniform(10.0, 30.0))
    kind = "dead" if rng.uniform() < 0.7 else "stuck"
    fault = (ThrusterFault(j, at, kind, reported=False),)
    off = sc.replace_tuning(thrust_allocator={"failure_detection": False})
    out = {"seed": seed, "j": j, "at": at, "kind": kind, "alpha": sc.alpha}
    healthy = run_closed_loop(sc, vehicle)
    out["healthy_s"] = float(healthy.t[-1])
    out["false_alarms"] = len(healthy.detected)
    faulty = run_closed_loop(dataclasses.replace(sc, thruster_faults=fault), vehicle)
    out["found"] = faulty.detected[:1]
    out["finished"] = faulty.t_finish is not None
    out["cross_track_max_m"] = faulty.metrics["cross_track_max_m"]
    blind = run_closed_loop(dataclasses.replace(off, thruster_faults=fault), vehicle)
    after = blind.t > at
    mismatch = blind.f_cmd[after, j] - blind.f[after, j]
    out["idle"] = bool(np.sqrt(np.mean(mismatch ** 2)) < DetectorParams().min_force) \
        if after.any() else True
    shows = np.flatnonzero(np.abs(mismatch) >= DetectorParams().min_force)
    out["shows"] = float(blind.t[after][shows[0]]) if shows.size else None
    out["noisy_false"] = [replay(vehicle, healthy, NOISE, 10 * seed + s) for s in range(3)]
    out["noisy_found"] = [replay(vehicle, blind, NOISE, 10 * seed + s) for s in range(3)]
    return out


def summary(results, wall):
    hours = sum(r["healthy_s"] for r in results) / 3600.0
    fa = sum(r["false_alarms"] for r in results)
    fa_noise = sum(1 for r in results for x in r["noisy_false"] if x is not None)
    print(f"{len(results)} random runs ({hours:.2f} h of simulated motion, {wall:.0f} s wall)")
    print(f"false alarms, healthy runs: {fa} in the loop; {fa_noise} of {3 * len(results)} "
          f"noisy replays ({3 * hours:.2f} h)")
    for label, key in (("in the loop", "found"), ("with odometry noise", "noisy_found")):
        for kind in ("dead", "stuck"):
            times, since, wrong, missed, idle, n = [], [], 0, 0, 0, 0
            for r in (r for r in results if r["kind"] == kind):
                for x in (r["found"][:1] or [None]) if key == "found" else r[key]:
                    n += 1
                    if x is None:
                        idle += r["idle"]
                        missed += not r["idle"]
                    elif x[1] != r["j"]:
                        wrong += 1
                    else:
                        times.append(x[0] - r["at"])
                        since.append(x[0] - (r["shows"] if r["shows"] is not None else r["at"]))
            t, t2 = np.array(times), np.array(since)
            tt = (f"after median {np.median(t):.1f} s, 90 % within {np.percentile(t, 90):.1f} "
                  f"s, max {t.max():.1f} s; after it shows (command - force >= 2 N) median "
                  f"{np.median(t2):.1f} s, 90 % within {np.percentile(t2, 90):.1f} s, max "
                  f"{t2.max():.1f} s") if t.size else ""
            print(f"  {label}, {kind}: found {len(times)} of {n} {tt}; wrong thruster {wrong}; "
                  f"not found: harmless {idle}, missed {missed}")
    xt = [r["cross_track_max_m"] for r in results]
    print(f"failing runs (detector in the loop) finished: {sum(r['finished'] for r in results)} "
          f"of {len(results)}; cross-track max median {np.median(xt):.3f} m, largest "
          f"{np.max(xt):.3f} m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=60)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1000)
    a = ap.parse_args()
    t0 = time.perf_counter()
    seeds = range(a.seed, a.seed + a.runs)
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as pool:
            results = list(pool.map(one, seeds))
    else:
        results = [one(s) for s in seeds]
    summary(results, time.perf_counter() - t0)
    bad = [r for r in results if r["false_alarms"] or any(x is not None for x in r["noisy_false"])
           or (not r["idle"] and (not r["found"] or r["found"][0][1] != r["j"]))]
    for r in bad:
        print("  look at:", {k: r[k] for k in ("seed", "j", "kind", "at", "alpha", "found",
                                               "false_alarms", "noisy_false", "idle")})


if __name__ == "__main__":
    main()
