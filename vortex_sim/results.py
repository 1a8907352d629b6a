"""docs/results.md: chapter 7 of the thesis, reproduced claim by claim, and what we add.

``.venv/bin/python -m vortex_sim.results [--jobs N]`` runs ``config/studies/chapter7.yaml`` and
``config/studies/beyond.yaml`` (in-process loop, through :mod:`vortex_sim.study`), copies the
figures that matter to ``docs/results/`` and writes ``docs/results.md``: the tables, and for each
claim of chapter 7 whether this implementation reproduces it, how it differs and why, with the
numbers. Every number in the document comes from those runs.
"""
from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from vortex_common.cliutil import ArgumentParser, run_cli

from .study import load_study, markdown_table, monte_carlo_summary, run_study, write_figures

PROG = "vortex-results"
COMMAND = ".venv/bin/python -m vortex_sim.results"
REPO = Path(__file__).resolve().parents[1]


class Rows:
    """The rows of a study by experiment and label."""

    def __init__(self, rows: Sequence[Mapping[str, Any]]) -> None:
        self.rows = list(rows)
        self.by = {(r["experiment"], r["label"]): r for r in rows}

    def m(self, exp: str, label: str, key: str) -> float:
        v = self.by[(exp, label)]["metrics"][key]
        return math.nan if v is None else float(v)

    def exp(self, name: str) -> list[Mapping[str, Any]]:
        return [r for r in self.rows if r["experiment"] == name]


def verdict(ok: bool, partly: bool = False) -> str:
    return "**reproduced**" if ok else ("**partly**" if partly else "**not reproduced**")


def mean_tangent_length(scenario: str) -> float:
    """Mean |p_d^s| [m per unit s] over the path of a scenario (the gradient law's scale)."""
    from .closed_loop import build_path
    from .scenario import load_scenario
    sc = load_scenario(scenario)
    path = build_path(sc.waypoints, sc.tuning.lam)
    th = np.linspace(0.0, 1.0, 201)
    return float(np.mean([np.hypot(*path.sample(i, th)["dp"].T).mean() for i in range(path.n_segments)]))


def mu_figure(b: Rows, out: Path) -> Path:
    """Along-track error (RMS and mean) and cross-track RMS against mu, both paths."""
    from matplotlib.figure import Figure

    from .plots import save
    fig = Figure(figsize=(11, 3.8), constrained_layout=True)
    ax = fig.subplots(1, 3)
    for exp, name in (("mu_sweep", "path A, first tuning"), ("mu_sweep_7_2", "sec. 7.2 path, alpha +0.5")):
        rs = b.exp(exp)
        mu = np.array([r["params"]["tuning.guidance.mu"] for r in rs])
        x = np.where(mu > 0, mu, 0.005)                 # mu = 0 drawn at the left edge
        for a, key in zip(ax, ("along_track_rms_m", "along_track_mean_m", "cross_track_rms_m")):
            a.semilogx(x, [r["metrics"][key] for r in rs], "o-", label=name)
    for a, lab in zip(ax, ("along-track RMS [m]", "along-track mean [m]", "cross-track RMS [m]")):
        a.set_xlabel(r"$\mu$ (0 drawn at 0.005)")
        a.set_ylabel(lab)
        a.axvline(0.02, color="k", lw=0.8, ls=":")
        a.grid(alpha=0.3, which="both")
    ax[0].legend(fontsize=8)
    fig.suptitle(r"Unit-tangent gradient law (6.5): the along-track error against $\mu$ "
                 r"(dotted: the thesis's $\mu$ = 0.02)")
    return save(fig, out / "mu_sweep.png")


def mc_figure(b: Rows, out: Path) -> Path:
    from matplotlib.figure import Figure

    from .plots import save
    fig = Figure(figsize=(11, 3.8), constrained_layout=True)
    ax = fig.subplots(1, 2)
    for exp, lab in (("mc_thesis", "thesis controller"), ("mc_ours", "lead filter + integral action")):
        rs = b.exp(exp)
        for a, key in zip(ax, ("cross_track_max_m", "heading_error_max_deg")):
            v = [r["metrics"][key] for r in rs if r["metrics"][key] is not None]
            a.hist(v, bins=15, alpha=0.6, label=lab)
    ax[0].set_xlabel("cross-track error, max [m]")
    ax[1].set_xlabel("heading error, max [deg]")
    for a in ax:
        a.set_ylabel("runs")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("Monte Carlo: random 8-waypoint paths, model error, bias and thruster lag drawn per run")
    return save(fig, out / "monte_carlo.png")


def document(c: Rows, b: Rows, figs: Mapping[str, str]) -> str:  # noqa: C901 - one document
    """The text of docs/results.md from the rows of both studies."""
    P = lambda exp, lab, key, f="{:.3f}": f.format(c.m(exp, lab, key))  # noqa: E731
    L = []
    L += [
        "# Results: chapter 7 of the thesis, reproduced, and what we add",
        "",
        f"Regenerate with `{COMMAND}` (about two minutes on two cores; `--jobs N`). It runs "
        "`config/studies/chapter7.yaml` (every experiment of sec. 7.1-7.2 in the thesis's "
        "configuration) and `config/studies/beyond.yaml` (our additions beside it) in the "
        "in-process closed loop through `vortex-study`, and writes this file and `docs/results/`. "
        "Every number below comes from those runs.",
        "",
        "**The thesis's configuration** (chapter7.yaml): its controller, (6.15)-(6.22) with "
        "K1 = diag(0.5, 0.5, 1.0), K2 = diag(20, 20, 4), kappa = 0.5 and no lag compensation; the "
        "6-DOF plant (4.9) with the 0.4 s first-order thruster lag of ch. 7 and the T200 force "
        "bounds (the thesis saturates body forces \"beyond the calculated max thrust by good "
        "margin\"; we saturate the eight thrusters, which is stricter); RK4 at the 50 Hz control "
        "rate; the allocation of sec. 3.3 (bounded least squares on the plain 2-norm of the "
        "wrench error, no priority levels; the stack's weighted, prioritised default is compared "
        "under \"Beyond the thesis\"). Speeds start and end at rest (no step), a full stop holds zero speed for its "
        "dwell. Errors are over the path-following phase; cross-track and along-track are the "
        "path-frame components (4.1e) of p - p_d(s), the distance to the path is to the nearest "
        "point of the whole path (at sharp turns the path-frame component understates it), "
        "heading error psi - psi_d, speed error sqrt(u^2 + v^2) - u_d, the oscillation metric the "
        "RMS yaw acceleration, the energy the ideal (actuator-disk) thruster energy.",
        "",
    ]
    # ------------------------------------------------------------------ 7.1.1
    mu0, mu2 = "mu=0", "mu=0.02"
    cross_a = c.m("a_mu", mu0, "cross_track_max_m")
    head_a = c.m("a_mu", mu0, "heading_error_max_deg")
    L += ["## Sec. 7.1.1, path A", "", markdown_table(c.exp("a_mu") + c.exp("a_u_max")[1:] +
                                                   c.exp("a_a_max")[1:] + c.exp("a_lambda")[1:]), ""]
    L += [f"![path A, lambda]({figs['a_lambda']})", ""]
    L += [f"1. *\"The path tracking is quite satisfactory\"* (first tuning u_d,max 0.5, "
          f"u_dot_d,max 0.2, lambda 0.35, mu 0): {verdict(cross_a < 0.25)}. Cross-track error at "
          f"most {cross_a:.3f} m (distance to the path {P('a_mu', mu0, 'distance_to_path_max_m')} m), "
          f"along-track mean {P('a_mu', mu0, 'along_track_mean_m', '{:+.3f}')} m.",
          f"2. *\"In the waypoint transitions the reference heading changes too fast\"*: "
          f"{verdict(head_a > 10.0)}. The heading error peaks at {head_a:.1f} deg just after the "
          f"waypoints (RMS {P('a_mu', mu0, 'heading_error_rms_deg', '{:.1f}')} deg): the C3 "
          "segments bend within about lambda of each waypoint, so psi_d turns at hundreds of "
          "deg/s there at 0.5 m/s."]
    a_r, a_m = c.m("a_mu", mu2, "along_track_rms_m"), c.m("a_mu", mu0, "along_track_rms_m")
    c_r, c_m = c.m("a_mu", mu2, "cross_track_rms_m"), c.m("a_mu", mu0, "cross_track_rms_m")
    pA = mean_tangent_length("path_a")
    sw = b.exp("mu_sweep_7_2")
    mean_at = {r["params"]["tuning.guidance.mu"]: r["metrics"]["along_track_mean_m"] for r in sw}
    rms_at = {r["params"]["tuning.guidance.mu"]: r["metrics"]["along_track_rms_m"] for r in sw}
    L += [f"3. *\"mu = 0.02: the along-track error oscillates about zero, and the cross-track "
          f"error also decreases\"*: {verdict(False, partly=True)}: a small effect. "
          f"Along-track RMS {a_m:.4f} -> {a_r:.4f} m ({100 * (a_r / a_m - 1):+.0f} %), "
          f"cross-track RMS {c_m:.4f} -> {c_r:.4f} m ({100 * (c_r / c_m - 1):+.0f} %), heading "
          f"and duration unchanged. Why (figure below): (i) here the along-track "
          f"error is about zero already with mu = 0 (mean "
          f"{P('a_mu', mu0, 'along_track_mean_m', '{:+.3f}')} m): s is integrated at every "
          "control step, so the thesis's along-track oscillation \"due to the discrete change in "
          "reference value\" does not arise, and the controller itself closes an along-track "
          "error at the rate K1 + kappa = 1.0 1/s. (ii) Units: omega = mu (eta_d^s)' (eta - eta_d) "
          "/ |eta_d^s| is in path variable per second, so an along-track error e moves the "
          f"reference at mu |p_d^s| e m/s: mu has units of 1/(m s) per unit s, and its physical "
          f"rate is mu |p_d^s|. On path A |p_d^s| averages {pA:.1f} m per unit s (about a "
          f"segment length), so mu = 0.02 is a rate of {0.02 * pA:.2f} 1/s, {1.0 / (0.02 * pA):.0f} "
          "times slower than the controller's own. (iii) The speed only scales the error "
          "it acts on. Where there is a steady along-track lag, the law works as designed: on "
          f"the sec. 7.2 path with the heavier plant (alpha +0.5) the mean lag is "
          f"{mean_at[0.0]:+.3f} m with mu = 0, {mean_at[0.02]:+.3f} m with 0.02, "
          f"{mean_at[0.3]:+.3f} m with 0.3 and {mean_at[3.0]:+.3f} m with 3 (RMS {rms_at[0.0]:.3f} "
          f"-> {rms_at[3.0]:.3f} m). A mu of order (K1 + kappa) / |p_d^s| = {1.0 / pA:.2f} "
          "is needed to matter.",
          ""]
    L += [f"![mu sweep]({figs['mu']})", ""]
    t5, t1 = c.m("a_u_max", "u_max=0.5", "duration_s"), c.m("a_u_max", "u_max=0.1", "duration_s")
    L += [f"4. *\"Reducing u_d improves tracking ... it takes five times longer with u_d,max = "
          f"0.1\"*: {verdict(c.m('a_u_max', 'u_max=0.1', 'heading_error_max_deg') < head_a and 3.5 < t1 / t5 < 6.5)}. "
          f"Heading error max {head_a:.1f} -> {P('a_u_max', 'u_max=0.1', 'heading_error_max_deg', '{:.1f}')} deg, "
          f"cross-track max {cross_a:.3f} -> {P('a_u_max', 'u_max=0.1', 'cross_track_max_m')} m; "
          f"{t5:.1f} s -> {t1:.1f} s ({t1 / t5:.1f} times longer; the thesis: five).",
          f"5. *u_dot_d,max 0.1 instead of 0.2 (fig. 7.9): the speed behaves as desired in the "
          f"start and stop phases*: {verdict(c.m('a_a_max', 'a_max=0.1', 'speed_error_rms_mps') <= c.m('a_a_max', 'a_max=0.2', 'speed_error_rms_mps'))}. "
          f"Speed error RMS {P('a_a_max', 'a_max=0.2', 'speed_error_rms_mps')} -> "
          f"{P('a_a_max', 'a_max=0.1', 'speed_error_rms_mps')} m/s, at the cost of "
          f"{c.m('a_a_max', 'a_max=0.1', 'duration_s') - t5:.1f} s. (Our ramps are on arc length "
          "with the thesis's k; one tanh ramp peaks at 0.385 u_dot_d,max, so the bound is "
          "conservative as in the thesis.)",
          f"6. *lambda = 1.5: \"the cross-track error in the same range as for the initial "
          f"simulation\"*: {verdict(False, partly=True)}: better than the same range. Cross-track max "
          f"{cross_a:.3f} -> {P('a_lambda', 'lambda=1.5', 'cross_track_max_m')} m and heading max "
          f"{head_a:.1f} -> {P('a_lambda', 'lambda=1.5', 'heading_error_max_deg', '{:.1f}')} deg "
          "in the same time: rounder turns are easier to follow (the thesis's figure 7.10 "
          "shows the path; its cross-track numbers are not given).",
          ""]
    lag = c.exp("a_lag")
    L += ["Thruster lag (ch. 7: T = 0.4 s, \"conservative\"), same runs:", "",
          markdown_table(lag, experiment=False), "",
          f"The cross-track peak grows with T ({lag[0]['metrics']['cross_track_max_m']:.3f} m "
          f"without lag, {lag[-1]['metrics']['cross_track_max_m']:.3f} m at 0.8 s); the heading "
          "peak does not change: it is set by the reference, not the actuators.", ""]
    # ------------------------------------------------------------------ 7.1.2
    B = lambda lab, key: c.m("b_cases", lab, key)  # noqa: E731
    first, slow, stops = ("first tuning (0.5, 0.2, mu 0)", "slow (0.1, 0.09, mu 0.02)",
                          "stops (0.5, 0.1, mu 0.03), 3 s dwell")
    down, l5, l10 = ("slow down to 20 % (0.5, 0.1, mu 0.03)", "lambda 5 (0.15, 0.1, mu 0.03)",
                     "lambda 10 (0.15, 0.1, mu 0.03)")
    L += ["## Sec. 7.1.2, path B", "", markdown_table(c.exp("b_cases"), experiment=False), "",
          f"![path B]({figs['b_cases']})", ""]
    L += [f"7. *u_d,max 0.1, u_dot_d,max 0.09, mu 0.02: \"the path following is desirable\" but "
          f"\"the tracking of desired heading is not satisfactory\"*: "
          f"{verdict(B(slow, 'cross_track_max_m') < 0.1 and B(slow, 'heading_error_max_deg') > 10)}. "
          f"Cross-track max {B(slow, 'cross_track_max_m'):.3f} m, heading error max "
          f"{B(slow, 'heading_error_max_deg'):.1f} deg at the 90 deg turns (first tuning: "
          f"{B(first, 'heading_error_max_deg'):.1f} deg).",
          f"8. *Stopping at the transitions (0.5, 0.1, mu 0.03): \"the results of trajectory "
          f"following in both position and heading were satisfactory ... despite three long stops, "
          f"the total operation time was less than three times\" that of the slow run*: "
          f"{verdict(B(stops, 'heading_error_max_deg') < 6 and B(stops, 'duration_s') < 3 * B(slow, 'duration_s'))}. "
          f"With a full stop and a 3 s dwell at each waypoint the heading error is at most "
          f"{B(stops, 'heading_error_max_deg'):.1f} deg, the cross-track error "
          f"{B(stops, 'cross_track_max_m'):.3f} m, in {B(stops, 'duration_s'):.0f} s: "
          f"{B(stops, 'duration_s') / B(slow, 'duration_s'):.2f} times the slow run "
          f"({B(slow, 'duration_s'):.0f} s), faster than it. Slowing down to 20 % instead of "
          f"stopping is quicker ({B(down, 'duration_s'):.0f} s) but leaves "
          f"{B(down, 'heading_error_max_deg'):.1f} deg: the heading reference still turns 90 deg "
          "within a few tens of cm.",
          f"9. *lambda = 5 (0.15, 0.1, mu 0.03): \"satisfactory in terms of path following and "
          f"trajectory tracking for the heading\"*: {verdict(B(l5, 'heading_error_max_deg') < 6)}. "
          f"Heading error max {B(l5, 'heading_error_max_deg'):.2f} deg, cross-track "
          f"{B(l5, 'cross_track_max_m'):.3f} m, {B(l5, 'duration_s'):.0f} s.",
          f"10. *lambda = 10: \"the path generated will contain undesirable shapes\" (fig. 7.18)*: "
          f"{verdict(True)} (see the tracks above: the path swings far outside the waypoint "
          f"polygon). It is still followed (heading max {B(l10, 'heading_error_max_deg'):.1f} "
          f"deg) in {B(l10, 'duration_s'):.0f} s against {B(l5, 'duration_s'):.0f} s. Beyond "
          "about 1.84 times the chord the C3 segment doubles back and the path generator refuses "
          "the waypoint.",
          ""]
    # ------------------------------------------------------------------ 7.2
    R = lambda a, ki, key: c.m("robustness", f"model_error_alpha={a:g} Ki={ki}", key)  # noqa: E731
    PD, PI = "0,0,0", "2,2,0.5"
    L += ["## Sec. 7.2, robustness against model error", "",
          "u_d,max 0.2, u_dot_d,max 0.05, mu 0.02, lambda 0.8 on path A's waypoints; the plant's "
          "M and D are (1 + alpha) times the controller's (7.1); integral gain Ki = diag(2, 2, 0.5) "
          "where marked.", "", markdown_table(c.exp("robustness"), experiment=False), ""]
    osc = lambda a, ki: R(a, ki, "yaw_acceleration_rms_deg_s2")  # noqa: E731
    L += [f"11. *alpha = 0: the system performs well*: {verdict(R(0, PD, 'cross_track_max_m') < 0.05)}: "
          f"cross-track {R(0, PD, 'cross_track_max_m'):.3f} m, heading {R(0, PD, 'heading_error_max_deg'):.1f} deg.",
          f"12. *alpha = +0.5: worse but acceptable, \"the cross-track error is within 0.25 m, "
          f"and the deviation between psi and psi_d does not exceed approximately six degrees\"*: "
          f"{verdict(R(0.5, PD, 'cross_track_max_m') <= 0.25 and R(0.5, PD, 'heading_error_max_deg') <= 6.5, partly=R(0.5, PD, 'cross_track_max_m') <= 0.25)}. "
          f"Cross-track {R(0.5, PD, 'cross_track_max_m'):.3f} m (worse than nominal "
          f"{R(0, PD, 'cross_track_max_m'):.3f} m), heading {R(0.5, PD, 'heading_error_max_deg'):.1f} deg. "
          "In the thesis's configuration (no lag compensation) the heading peaks are above "
          "six degrees on this path already for alpha = 0; our lead filter brings them under "
          "six (table below). The peaks are set by the reference at the waypoints, not by the "
          "model error.",
          f"13. *Integral action: \"the results ... are satisfactorily\"*: "
          f"{verdict(R(0.5, PI, 'cross_track_rms_m') < R(0.5, PD, 'cross_track_rms_m') and abs(R(0.5, PI, 'along_track_mean_m')) < 0.5 * abs(R(0.5, PD, 'along_track_mean_m')))}. "
          f"Cross-track RMS {R(0.5, PD, 'cross_track_rms_m'):.4f} -> {R(0.5, PI, 'cross_track_rms_m'):.4f} m, "
          f"the along-track lag {R(0.5, PD, 'along_track_mean_m'):+.3f} -> {R(0.5, PI, 'along_track_mean_m'):+.3f} m, "
          f"speed error RMS {R(0.5, PD, 'speed_error_rms_mps'):.3f} -> {R(0.5, PI, 'speed_error_rms_mps'):.3f} m/s.",
          f"14. *alpha = -0.5: \"more oscillatory ... most evident in the heading and speed\"*: "
          f"{verdict(osc(-0.5, PD) > 1.5 * osc(0.5, PD))}. RMS yaw acceleration "
          f"{osc(-0.5, PD):.1f} deg/s^2 against {osc(0.5, PD):.1f} (alpha +0.5) and "
          f"{osc(0, PD):.1f} (nominal); the lighter plant is the more aggressively tuned loop.",
          f"15. *Integral action \"will not counteract the oscillatory behaviour, if anything, make "
          f"matters worse\"*: {verdict(osc(-0.5, PI) > 0.95 * osc(-0.5, PD), partly=True)}: it does "
          f"not counteract it (RMS yaw acceleration {osc(-0.5, PD):.1f} -> {osc(-0.5, PI):.1f} "
          f"deg/s^2, {100 * (osc(-0.5, PI) / osc(-0.5, PD) - 1):+.0f} %), nor make it worse; it "
          f"removes the position offsets (along-track {R(-0.5, PD, 'along_track_mean_m'):+.3f} -> "
          f"{R(-0.5, PI, 'along_track_mean_m'):+.3f} m).",
          ""]
    # ------------------------------------------------------------------ update laws
    L += ["## The two update laws side by side", "",
          "Tracking (mu = 0, omega = 0) and the unit-tangent gradient law (mu = 0.02, (6.5)), "
          "each with and without integral action, on path A at the first tuning and on the "
          "sec. 7.2 path with the heavier plant:", "",
          markdown_table(c.exp("laws_a") + c.exp("laws_7_2")), "",
          "With the thesis's mu the two laws are within a few per cent of each other on every "
          "metric; integral action is what removes the model error's along-track lag. The "
          "gradient law only separates from tracking at mu of order 0.3-3 (above).", ""]
    # ------------------------------------------------------------------ beyond
    lead = Rows(b.exp("lead") + b.exp("lead_7_2"))
    Ld = lambda lab, key: lead.m("lead", lab, key)  # noqa: E731
    L7 = lambda a, t, key: lead.m("lead_7_2", f"model_error_alpha={a:g} lag_compensation_s={t:g}", key)  # noqa: E731
    al = Rows(b.exp("allocation"))
    A = lambda lab, key: al.m("allocation", lab, key)  # noqa: E731
    ct, hd = "cross_track_max_m", "heading_error_max_deg"
    L += ["## Beyond the thesis", "",
          "### Allocation: range weights and priority levels, beside sec. 3.3's", "",
          markdown_table(b.exp("allocation"), experiment=False), "",
          "The stack's allocator (`/**` in config/tuning.yaml) weights each DOF's wrench error by "
          "one over its attainable range and, under saturation, meets heave, roll and pitch "
          "first, then yaw, then surge and sway; sec. 3.3's is the plain 2-norm with no levels "
          "(all the runs above use it). On the chapter-7 paths the saturation comes from yaw and "
          "sway at the waypoints, not from heave or attitude. There the range weights, which "
          "count a newton-metre of yaw error for more than a newton of sway (the yaw range is "
          "the smaller), give sway's share to yaw, and the levels (sway below yaw) add a little "
          "to that: the cross-track error grows and the heading gains nothing. "
          f"Thesis controller, path A: cross-track max {A('path A, sec. 3.3', ct):.3f} m with "
          f"sec. 3.3's allocation, {A('path A, range weights', ct):.3f} m with range weights, "
          f"{A('path A, range weights + priority', ct):.3f} m with the levels too (heading max "
          f"{A('path A, sec. 3.3', hd):.1f} / {A('path A, range weights', hd):.1f} / "
          f"{A('path A, range weights + priority', hd):.1f} deg); path B "
          f"{A('path B, sec. 3.3', ct):.3f} / {A('path B, range weights', ct):.3f} / "
          f"{A('path B, range weights + priority', ct):.3f} m (heading "
          f"{A('path B, sec. 3.3', hd):.1f} / {A('path B, range weights', hd):.1f} / "
          f"{A('path B, range weights + priority', hd):.1f} deg). With the lead filter as well (the "
          f"stack as shipped) path B's cross-track peak is {A('path B, as shipped (+ lead)', ct):.3f} m. "
          "The levels are for wishes the chapter-7 paths do not make, a surge wish that would "
          "take the yaw or the heave (`vortex-allocate`, the allocation tests); at the first "
          "tuning's corners, where every DOF asks for more than the thrusters have, sec. 3.3's "
          "plain norm keeps the vehicle nearer its path.", "",
          "### Thruster-lag compensation (our lead filter), beside the thesis's controller", "",
          markdown_table(b.exp("lead") + b.exp("lead_7_2")), "",
          f"The lead `(1 + 0.4 s)/(1 + 0.1 s)` on the wrench (`controller.lag_compensation_s`) "
          f"cuts the heading peaks of the sec. 7.2 runs (alpha 0: {L7(0, 0, 'heading_error_max_deg'):.1f} -> "
          f"{L7(0, 0.4, 'heading_error_max_deg'):.1f} deg, +0.5: {L7(0.5, 0, 'heading_error_max_deg'):.1f} -> "
          f"{L7(0.5, 0.4, 'heading_error_max_deg'):.1f}, -0.5: {L7(-0.5, 0, 'heading_error_max_deg'):.1f} -> "
          f"{L7(-0.5, 0.4, 'heading_error_max_deg'):.1f}), which then meet the thesis's six degrees. At "
          f"the first tuning it trades cross-track for heading where the thrusters saturate "
          f"(path A cross-track {Ld('path A, thesis', 'cross_track_max_m'):.3f} -> "
          f"{Ld('path A, lead', 'cross_track_max_m'):.3f} m, path B {Ld('path B, thesis', 'cross_track_max_m'):.3f} -> "
          f"{Ld('path B, lead', 'cross_track_max_m'):.3f} m) at a higher energy. It acts on the "
          "wrench the thrusters can deliver (the allocator's achieved wrench): acting on the raw "
          "controller output it turned an unattainable feedforward spike at a sharp waypoint into "
          "a long undershoot of the opposite sign, and on random 20-waypoint walks the vehicle "
          "made one to six extra full turns (11 of 12 walks; `test_no_extra_turns_on_a_random_walk`).",
          ""]
    ideal = Rows(b.exp("ideal_thrusters"))
    L += ["### Ideal thrusters", "", markdown_table(b.exp("ideal_thrusters"), experiment=False), "",
          f"Without force bounds (`no_saturation`: allocation T^+ tau, plant unclipped) path B's "
          f"cross-track error falls from {ideal.m('ideal_thrusters', 'T200 bounds', 'cross_track_max_m'):.3f} "
          f"to {ideal.m('ideal_thrusters', 'no bounds', 'cross_track_max_m'):.3f} m and the heading peak "
          f"from {ideal.m('ideal_thrusters', 'T200 bounds', 'heading_error_max_deg'):.0f} to "
          f"{ideal.m('ideal_thrusters', 'no bounds', 'heading_error_max_deg'):.0f} deg, for "
          f"{ideal.m('ideal_thrusters', 'no bounds', 'thrust_energy_J'):.0f} J instead of "
          f"{ideal.m('ideal_thrusters', 'T200 bounds', 'thrust_energy_J'):.0f} J: the thesis's "
          "\"too fast\" heading reference is infeasible for the T200s, not for the controller.", ""]
    L += ["### Monte-Carlo robustness", "",
          "Random 8-waypoint paths (legs 3-6 m, turns up to 60 deg), alpha uniform in "
          "[-0.5, 0.5], a constant bias of up to 2 N in surge and sway and 0.2 N m in yaw, the "
          "thruster time constant uniform in [0.2, 0.6] s, drawn per run from seed 2019 (the same "
          "draws for both controllers); sec. 7.2 tuning. A run succeeds if it finishes its path "
          "with the cross-track error within 0.25 m and the heading error within 10 deg.", "",
          "| controller | runs | success | cross-track max p50 / p90 / max [m] | heading max p50 / p90 / max [deg] |",
          "|---|---|---|---|---|"]
    for exp, lab in (("mc_thesis", "thesis (PD, no lead)"), ("mc_ours", "lead filter + integral action")):
        s = monte_carlo_summary(b.exp(exp))
        ct, hd = s["cross_track_max_m"], s["heading_error_max_deg"]
        L.append(f"| {lab} | {s['runs']} | {100 * s['success_rate']:.0f} % | "
                 f"{ct[50]:.3f} / {ct[90]:.3f} / {ct['max']:.3f} | {hd[50]:.1f} / {hd[90]:.1f} / {hd['max']:.1f} |")
    L += ["", f"![Monte Carlo]({figs['mc']})", ""]
    return "\n".join(L) + "\n"


MISSION_HEADING = "## The mission study"


def replace_section(text: str, heading: str, section: str) -> str:
    """``text`` with the section that starts at the line ``heading`` (up to the next ``## ``
    heading or the end) replaced by ``section``, or ``section`` appended when there is none."""
    lines = text.splitlines(keepends=True)
    start = next((k for k, ln in enumerate(lines) if ln.rstrip() == heading), None)
    if start is None:
        return text.rstrip("\n") + "\n\n" + section
    end = next((k for k in range(start + 1, len(lines)) if lines[k].startswith("## ")), len(lines))
    return "".join(lines[:start]) + section + ("\n" + "".join(lines[end:]) if end < len(lines) else "")


def keep_missions(text: str, old: str) -> str:
    """``text`` (the chapter-7 part just written) with what ``old`` (results.md as it was) has
    from the mission study's heading on: that section (``--part missions`` writes it) and the
    sections after it, written by hand (why missions still fail)."""
    if MISSION_HEADING + "\n" not in old:
        return text
    kept = old[old.index(MISSION_HEADING + "\n"):].rstrip("\n") + "\n"
    if MISSION_HEADING + "\n" not in text:
        return text.rstrip("\n") + "\n\n" + kept
    return text[:text.index(MISSION_HEADING + "\n")] + kept


def mission_rows(folder: Path) -> tuple[list[dict[str, Any]], int]:
    """The rows a mission study recorded (``<folder>/runs/<experiment>/<label>.json``), in the
    study file's order, and how many runs the study has."""
    import json
    _, _, specs = load_study(REPO / "config" / "studies" / "missions.yaml")
    rows = [json.loads(f.read_text()) for f in (folder / "runs" / f"{s.stem}.json" for s in specs)
            if f.is_file()]
    if not rows:
        raise ValueError(f"--from {folder}: no runs of the mission study there; run it first")
    return rows, len(specs)


def timing_lines(files: Sequence[str]) -> list[str]:
    """A sentence per timing.json that vortex-study wrote: runs, jobs, wall time, load."""
    import json
    out = []
    for f in files:
        t = json.loads(Path(f).read_text())
        load = t.get("load_average")
        # (the study's own jobs make a load of about --jobs; more is other work)
        shared = load is not None and load[0] > min(t["jobs"], t["cpus"]) + 0.5
        out.append(f"- {t['runs']} runs with `--jobs {t['jobs']}` on {t['cpus']} cores: "
                   f"{t['wall_s'] / 60:.1f} min of wall time"
                   + ((f" (load average {load[0]:.1f} at the end"
                       + (": the cores were shared with other work)" if shared else ")"))
                      if load else ""))
    return ["Wall time (the whole study, on the machine of bench/README.md):", ""] + out


def missions_part(args) -> int:
    """Run (or, with --from, read) the mission study and put its section into results.md."""
    docs = Path(args.docs)
    folder = Path(args.source or (Path(args.out) / "missions"))
    if args.source is None:
        _, _, specs = load_study(REPO / "config" / "studies" / "missions.yaml")
        print(f"{PROG}: missions: {len(specs)} runs", file=sys.stderr)
        run_study(specs, folder, jobs=args.jobs)
    rows, planned = mission_rows(folder)
    from .mission_study import document_section
    timing = timing_lines(args.timing)
    if len(rows) < planned:
        timing = [f"**Only {len(rows)} of the study's {planned} runs had finished when this "
                  "section was written** (the table counts those).", ""] + timing
    section = document_section(rows, "missions", "out/study/missions", timing)
    md = docs / "results.md"
    md.write_text(replace_section(md.read_text() if md.is_file() else "", MISSION_HEADING, section))
    print(f"{PROG}: wrote the mission study's section of {md}")
    return 0


def main_args(argv: Sequence[str] | None) -> int:
    ap = ArgumentParser(prog=PROG, description="Regenerate docs/results.md from the chapter-7 "
                        "and beyond studies (and, with --part missions, its mission study).")
    ap.add_argument("--jobs", type=int, default=2, help="parallel processes (default 2)")
    ap.add_argument("--out", default=str(REPO / "out" / "results"),
                    help="folder for the runs (default out/results)")
    ap.add_argument("--docs", default=str(REPO / "docs"), help="where results.md goes")
    ap.add_argument("--part", choices=("chapter7", "missions"), default="chapter7",
                    help="chapter7: the chapter-7 and beyond studies (the mission study's "
                    "section is kept); missions: only the mission study's section")
    ap.add_argument("--from", dest="source", metavar="DIR", help="--part missions: the runs of "
                    "a vortex-study missions already run (its --out) instead of running it")
    ap.add_argument("--timing", action="append", default=[], metavar="FILE",
                    help="--part missions: a timing.json of vortex-study to report")
    args = ap.parse_args(argv)
    if args.part == "missions":
        return missions_part(args)
    docs, out = Path(args.docs), Path(args.out)
    fig_dir = docs / "results"
    fig_dir.mkdir(parents=True, exist_ok=True)
    rows = {}
    for name in ("chapter7", "beyond"):
        _, _, specs = load_study(REPO / "config" / "studies" / f"{name}.yaml")
        print(f"{PROG}: {name}: {len(specs)} runs", file=sys.stderr)
        rows[name] = Rows(run_study(specs, out / name, jobs=args.jobs))
        write_figures(rows[name].rows, out / name)
    figs = {}
    for key, src in (("a_lambda", out / "chapter7" / "a_lambda_tracks.png"),
                     ("b_cases", out / "chapter7" / "b_cases_tracks.png")):
        shutil.copy(src, fig_dir / src.name)
        figs[key] = f"results/{src.name}"
    figs["mu"] = f"results/{mu_figure(rows['beyond'], fig_dir).name}"
    figs["mc"] = f"results/{mc_figure(rows['beyond'], fig_dir).name}"
    text = document(rows["chapter7"], rows["beyond"], figs)
    md = docs / "results.md"
    md.write_text(keep_missions(text, md.read_text() if md.is_file() else ""))
    print(f"{PROG}: wrote {docs / 'results.md'} and {len(figs)} figures in {fig_dir}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli(PROG, main_args, argv)


if __name__ == "__main__":
    raise SystemExit(main())
