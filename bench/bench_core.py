"""Benchmark of the autonomy core: median and p99 time per call, and the closed loop's real-time factor.

Run:  .venv/bin/python bench/bench_core.py [--calls N]
Prints numbers; asserts nothing (speed is measured here, never in timed unit tests).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.optimize import lsq_linear

from vortex_control.allocation import ThrustAllocator
from vortex_control.backstepping import BacksteppingController
from vortex_control.failure_detector import FailureDetector
from vortex_control.vehicle import load_vehicle
from vortex_guidance.guidance import ManeuveringGuidance
from vortex_guidance.speed import SpeedAssignment
from vortex_sim.closed_loop import build_path, run_closed_loop
from vortex_sim.model import PlantParams, VehicleModel
from vortex_sim.scenario import load_scenario


def timed(fn, args_list, repeat=1):
    """Per-call wall times [us] of fn(*args) over args_list (cycled ``repeat`` times)."""
    out = []
    for _ in range(repeat):
        for args in args_list:
            t0 = time.perf_counter_ns()
            fn(*args)
            out.append((time.perf_counter_ns() - t0) / 1e3)
    return np.array(out)


def row(name, us, note=""):
    print(f"{name:<42}{np.median(us):>10.1f}{np.percentile(us, 99):>10.1f}  {note}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--calls", type=int, default=3000, help="calls per measurement")
    args = ap.parse_args()
    n = args.calls
    rng = np.random.default_rng(1)
    vehicle = load_vehicle()
    sc = load_scenario("path_a")
    tn = sc.tuning
    path = build_path(sc.waypoints, tn.lam)
    speed = SpeedAssignment(tn.speed, path)
    guidance = ManeuveringGuidance(path, speed, 0.02)
    ctl = BacksteppingController(vehicle.M3, vehicle.D3, tn.gains)
    alloc = ThrustAllocator.from_params(vehicle.thrusters)
    stack = ThrustAllocator.from_settings(vehicle.thrusters, tn.allocation)   # tuning.yaml
    detector = FailureDetector(vehicle)
    plant = PlantParams.from_vehicle(vehicle)
    model = VehicleModel(plant, eta0=sc.eta0)

    print(f"{'per call [us]':<42}{'median':>10}{'p99':>10}")
    s_vals = rng.uniform(0, path.n_segments, n)
    ij = [path.split(float(s)) for s in s_vals]
    row("path evaluate + heading", timed(lambda i, th: (path.evaluate(i, th), path.heading(i, th)), ij))
    row("speed assignment", timed(lambda s: speed.evaluate(s), [(float(s),) for s in s_vals]))

    etas = [np.array([rng.uniform(0, 20), rng.uniform(-1, 3), rng.uniform(-1, 1)]) for _ in range(n)]

    def guidance_step(eta):
        guidance.s = 1.3
        g = guidance.reference(eta)
        guidance.advance(g, 0.02)
        return g

    row("guidance step (reference + advance)", timed(guidance_step, [(e,) for e in etas]))
    refs = [guidance_step(e).ref for e in etas]
    nus = [rng.normal(scale=0.2, size=3) for _ in range(n)]
    row("controller step (6.15-6.22)", timed(lambda e, v, r: ctl.compute(e, v, r),
                                             list(zip(etas, nus, refs))))

    # Unsaturated: small wrenches whose pseudo-inverse is within the bounds
    small = [rng.normal(size=6) * [10, 10, 10, 1, 1, 3] for _ in range(n)]
    row("allocation, unsaturated", timed(alloc.allocate, [(w,) for w in small]))
    big = [rng.normal(size=6) * [120, 120, 150, 15, 15, 40] for _ in range(n)]
    big = [w for w in big if alloc.allocate(w).saturated][: max(200, n // 3)]
    t_ours = timed(alloc.allocate, [(w,) for w in big])
    T, lo, hi = vehicle.thrusters.T, vehicle.thrusters.f_min, vehicle.thrusters.f_max
    sub = big[:300]
    row("allocation, saturated (ours)", t_ours)
    t_stack = timed(stack.allocate, [(w,) for w in big])
    row("allocation, saturated (stack: priorities)", t_stack,
        "range weights + priority levels (config/tuning.yaml)")
    for method in ("trf", "bvls"):     # trf is lsq_linear's default
        t_lsq = timed(lambda w: lsq_linear(T, w, bounds=(lo, hi), method=method), [(w,) for w in sub])
        # same optimum: the residual norms agree (ours is never worse)
        gap = max(np.linalg.norm(T @ alloc.allocate(w).f - w)
                  - np.linalg.norm(T @ lsq_linear(T, w, bounds=(lo, hi), method=method).x - w)
                  for w in sub)
        row(f"allocation, saturated (lsq_linear {method})", t_lsq,
            f"ours {np.median(t_lsq) / np.median(t_ours):.0f}x faster; "
            f"max(ours - theirs) residual {gap:+.1e} N")

    clock = iter(range(10 ** 9))

    def detect(eta, nu):
        detector.update(next(clock) * 0.02, np.concatenate([eta[:2], [1.0, 0.0, 0.0], eta[2:]]),
                        np.concatenate([nu[:2], [0.0, 0.0, 0.0], nu[2:]]))
        detector.command(np.full(8, 3.0))
    row("failure detector, per odometry", timed(detect, list(zip(etas, nus))),
        "a test every 5th (0.1 s windows)")

    def cycle(eta, nu):
        guidance.s = 1.3
        g = guidance.reference(eta)
        out = ctl.compute(eta, nu, g.ref)
        tau = np.array([out.tau[0], out.tau[1], 5.0, 0.0, 0.0, out.tau[2]])
        a = stack.allocate(tau)
        detect(eta, nu)
        ctl.integrate(out, 0.02)
        guidance.advance(g, 0.02)
        return a

    row("control cycle (+ stack alloc, detector)", timed(cycle, list(zip(etas, nus))),
        "target <= 300 us")
    u = np.linalg.pinv(T) @ np.array([10, 2, 3, 0, 0, 1.0])
    row("model step (RK4, 6 DOF + 8 thruster lags)", timed(lambda: model.step(u, 0.02), [()] * n))

    for name in ("path_a", "path_b"):
        s = load_scenario(name)
        t0 = time.perf_counter()
        r = run_closed_loop(s, vehicle)
        wall = time.perf_counter() - t0
        print(f"closed loop {name}: {r.t[-1]:.1f} s simulated in {wall:.2f} s wall = "
              f"{r.t[-1] / wall:.0f}x real time (target >= 100x)")


if __name__ == "__main__":
    main()
