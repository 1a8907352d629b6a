"""Benchmark of the thrust allocator against the usual alternatives, on the same random wrenches.

Run:  .venv/bin/python bench/bench_allocation.py [--wrenches N] [--seed S]
Prints numbers; asserts nothing (speed is measured here, never in timed unit tests).

Wrenches: random directions in the space where each DOF is scaled by its attainable half range
(the allocator's default weights), magnitudes 0.2..1.7 half ranges, so that about half of them
are out of reach. For each method: the scaled residual ||W (T f - tau)||, the angle between
the scaled achieved and wanted wrenches (direction error), the scaled residual of each priority
level (heave/roll/pitch, yaw, surge/sway), and the time per call. Ratios are to this
allocator with the stack's settings (config/tuning.yaml), from the same run.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import lsq_linear

from vortex_control.allocation import DEFAULT_PRIORITY, ThrustAllocator
from vortex_control.vehicle import load_vehicle


def pinv_clip(P, lo, hi):
    """Pseudo-inverse, then each thruster clipped to its bounds (uuv_simulator's way)."""
    return lambda tau: np.clip(P @ tau, lo, hi)


def pinv_scale(P, lo, hi):
    """Pseudo-inverse, then all forces scaled by one factor until every one is within bounds
    (keeps the direction of the wrench, gives up magnitude)."""
    def alloc(tau):
        f = P @ tau
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(f > 0, f / hi, np.where(f < 0, f / lo, 0.0))
        return f / max(1.0, float(ratio.max()))
    return alloc


def lsq(T, w, lo, hi, method):
    """scipy's bounded least squares on the scaled problem min ||W (T f - tau)||."""
    A = w[:, None] * T
    return lambda tau: lsq_linear(A, w * tau, bounds=(lo, hi), method=method).x


def timed(fn, taus):
    out, us = [], []
    for tau in taus:
        t0 = time.perf_counter_ns()
        out.append(fn(tau))
        us.append((time.perf_counter_ns() - t0) / 1e3)
    return np.array(out), np.array(us)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--wrenches", type=int, default=2000, help="random wrenches (default 2000)")
    ap.add_argument("--seed", type=int, default=11)
    args = ap.parse_args()
    th = load_vehicle().thrusters
    T, lo, hi = th.T, th.f_min, th.f_max
    stack = ThrustAllocator.from_params(th, dof_weights="range", priority=DEFAULT_PRIORITY)
    weighted = ThrustAllocator.from_params(th, dof_weights="range")
    plain = ThrustAllocator.from_params(th)
    w = stack.dof_weights
    half = 1.0 / w
    rng = np.random.default_rng(args.seed)
    d = rng.normal(size=(args.wrenches, 6))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    taus = d * rng.uniform(0.2, 1.7, (args.wrenches, 1)) * half
    P = np.linalg.pinv(T)
    methods = [
        ("ours: range weights + priority (stack)", lambda t: stack.allocate(t).f),
        ("ours: range weights, no priority", lambda t: weighted.allocate(t).f),
        ("ours: plain 2-norm (before this issue)", lambda t: plain.allocate(t).f),
        ("pseudo-inverse + clipping", pinv_clip(P, lo, hi)),
        ("pseudo-inverse + uniform scaling", pinv_scale(P, lo, hi)),
        ("lsq_linear (bvls), scaled problem", lsq(T, w, lo, hi, "bvls")),
        ("lsq_linear (trf), scaled problem", lsq(T, w, lo, hi, "trf")),
    ]
    out = {}
    for name, fn in methods:
        f, us = timed(fn, taus)
        ach = f @ T.T
        e = w * (ach - taus)
        res = np.linalg.norm(e, axis=1)
        a, b = w * ach, w * taus
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
        ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        lv = [np.linalg.norm(e[:, list(rows)], axis=1) for rows in DEFAULT_PRIORITY]
        out[name] = dict(res=res, ang=ang, lv=lv, us=us)
    sat = np.array([stack.allocate(t).saturated for t in taus])
    ref = out[methods[0][0]]
    print(f"{args.wrenches} random wrenches, {sat.sum()} ({100 * sat.mean():.0f} %) out of "
          f"reach; scaled by the attainable half ranges {np.round(half, 2).tolist()}")
    print("residuals are scaled (1 = one half range); (x) = ratio to the first row")
    print(f"{'method':<40}{'residual':>15}{'direction error':>18}{'level residual, mean':>42}"
          f"{'time per call':>19}")
    print(f"{'':<40}{'mean':>15}{'mean / max [deg]':>18}{'Z,K,M':>14}{'N':>14}{'X,Y':>14}"
          f"{'median / p99 [us]':>19}")
    for name, _ in methods:
        r = out[name]
        res, ang, us = r["res"].mean(), r["ang"][sat], r["us"]
        ratio = res / ref["res"].mean()
        lv = "".join(f"{x.mean():.3f} ({x.mean() / max(rx.mean(), 1e-12):.1f})".rjust(14)
                     for x, rx in zip(r["lv"], ref["lv"]))
        print(f"{name:<40}{f'{res:.3f} ({ratio:.2f})':>15}"
              f"{f'{ang.mean():.1f} / {ang.max():.1f}':>18}{lv}"
              f"{f'{np.median(us):.1f} / {np.percentile(us, 99):.0f}':>19}")
    print("(direction errors over the wrenches out of reach; within reach the exact methods "
          "have none)")
    base = np.median(ref["us"])
    for name, _ in methods[3:]:
        print(f"  {name}: {np.median(out[name]['us']) / base:.2f}x the time of the first row")
    # The example: accelerating into a turn
    tau = np.array([200.0, 0, 0, 0, 0, 30.0])
    print("200 N surge + 30 N m yaw ->", end="")
    for name, fn in methods[:5]:
        ach = T @ fn(tau)
        print(f"\n  {name:<40} surge {ach[0]:6.2f} N, yaw {ach[5]:6.2f} N m", end="")
    print()
    # Reconfiguration on a health change (what the node does within a control step)
    t = []
    for k in range(40):
        h = np.ones(th.count)
        h[k % th.count] = (0.0, 0.5)[k % 2]
        t0 = time.perf_counter()
        stack.with_health(h)
        t.append((time.perf_counter() - t0) * 1e3)
    print(f"with_health (failed or derated thruster): median {np.median(t):.2f} ms, "
          f"max {np.max(t):.2f} ms (control period 20 ms)")


if __name__ == "__main__":
    main()
