"""The mission study: how often the RoboSub mission succeeds on random courses under
each perception preset, from the in-process mission loop (deterministic); no ROS.

:func:`course_runs` expands a study experiment's ``courses:`` block (course seeds x presets x
coin flips) into scenario overrides; :func:`mission_metrics` turns one run of
:func:`vortex_sim.mission_loop.run_mission_loop` into its row (outcome, collision and with what,
closest approach per class, risk handlings, retries, mission time); :func:`summary` and
:func:`document_section` make the table of success rates and the list of failed runs, each with
the commands that repeat it, for ``docs/results.md``.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from vortex_common.config import ConfigError
from vortex_supervisor.statecharts import ABORTING, COMPLETE

#: The fields of an experiment's ``courses:`` block.
COURSE_FIELDS = ("seeds", "presets", "coin_flips")
#: A run succeeds when the mission ends here and the hull touched nothing but the buoy.
SUCCESS_STATE = COMPLETE
#: Classes of the closest-approach columns (the obstacles as one class).
APPROACH_CLASSES = ("gate", "path_marker", "buoy", "bin", "torpedo_board", "octagon", "obstacle")
#: The goal each preset is measured against: the share of successful runs, and no
#: collision in any run.
GOALS = {"none": 1.0, "realistic": 0.95, "harsh": 0.80}
#: Every `every`-th pose of the run goes into the closest approach (50 Hz -> 10 Hz, as
#: test/missionutil.py's approaches()).
APPROACH_EVERY = 5


def course_runs(block: Any, where: str) -> list[tuple[dict, dict, dict]]:
    """(params, override, success) per run of a ``courses:`` block: ``seeds`` ([first, last],
    inclusive, or a list), ``presets`` (perception presets), ``coin_flips``. Each run's override
    names the generated course, the preset with the course's seed as the perception's, and the
    coin flip, and a description that says so (the base scenario's would name its own course);
    its label ``<seed> <preset> <flip>``."""
    from .perception import PRESETS
    from .world import COIN_FLIPS
    from .world_gen import parse_seed
    if not isinstance(block, Mapping):
        raise ConfigError(f"{where}: expected a mapping of {', '.join(COURSE_FIELDS)}")
    for k in block:
        if k not in COURSE_FIELDS:
            raise ConfigError(f"{where}.{k}: unknown field (allowed: {', '.join(COURSE_FIELDS)})")
    seeds = block.get("seeds")
    if not (isinstance(seeds, list) and len(seeds) == 2
            and all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)
            and seeds[0] <= seeds[1]):
        raise ConfigError(f"{where}.seeds: expected [first, last] (inclusive) course seeds, "
                          f"got {seeds!r}")
    first, last = (parse_seed(s, f"{where}.seeds") for s in seeds)
    seed_list = list(range(first, last + 1))
    presets = block.get("presets", ["none"])
    if not isinstance(presets, list) or not presets or any(p not in PRESETS for p in presets):
        raise ConfigError(f"{where}.presets: expected a list of {', '.join(PRESETS)}")
    flips = block.get("coin_flips", list(COIN_FLIPS))
    if not isinstance(flips, list) or not flips or any(f not in COIN_FLIPS for f in flips):
        raise ConfigError(f"{where}.coin_flips: expected a list of {', '.join(COIN_FLIPS)}")
    out = []
    for seed in seed_list:
        for preset in presets:
            for flip in flips:
                params = {"course": seed, "preset": preset, "coin_flip": flip}
                over = {"label": f"{seed} {preset} {flip}", "world": f"generated:{seed}",
                        "description": f"the random course of seed {seed}, coin flip {flip}, "
                                       f"perception preset {preset}",
                        "perception": {"preset": preset, "seed": seed},
                        "start": {"coin_flip": flip}}
                out.append((params, over, {}))
    return out


def mission_metrics(scenario, result, wall_s: float) -> dict[str, Any]:
    """The row of one mission run: ``outcome`` (the final state), ``success``, ``collisions``
    (names of what the hull reached that it was not meant to), ``touched`` (the buoys it
    touched), ``closest`` (class -> closest approach [m]), ``risk_handlings`` (entries into
    RiskHandling), ``retries`` (the tasks' retries used), ``mission_time_s`` (start to the end
    state; None when the mission did not end), ``last_state`` (where a mission that did not end
    was), ``task_time_s`` (task -> seconds in it, :func:`task_times`), ``sim_s`` and ``wall_s``;
    ``collision_last_in_view_s``: for each moving obstacle hit,
    how long before the collision it was last in the camera's view (:func:`last_in_view`;
    None: never)."""
    from .shapes import load_hull
    from .world import hull_clearances
    every = APPROACH_EVERY
    approaches = hull_clearances(scenario.world, load_hull(), result.t[::every],
                                 result.eta[::every])
    closest: dict[str, float] = {}
    for a in approaches:
        closest[a.cls] = min(closest.get(a.cls, math.inf), float(a.distance))
    mm = result.manager
    outcome = result.outcome
    done = outcome.startswith(("MissionComplete", "MissionFailed"))
    started = float(mm.o.started_t)
    end_t = result.states[-1][0] if done and result.states else math.nan
    collisions = [a.name for a in approaches if a.collision]
    at = {a.name: a.reached_at for a in approaches if a.collision}
    moving = {o.name for o in scenario.world.obstacles}
    return {
        "outcome": outcome if done else f"not finished in {scenario.duration:g} s",
        "success": outcome == SUCCESS_STATE and not collisions,
        "collisions": collisions,
        "collision_at_s": at,
        "collision_last_in_view_s": {
            n: last_in_view(scenario, result.t, result.eta, n, at[n])
            for n in collisions if n in moving and at.get(n) is not None},
        "touched": [a.name for a in approaches if a.touched],
        "closest": {c: closest[c] for c in APPROACH_CLASSES if c in closest},
        "risk_handlings": int(sum(1 for _t, on in result.risk if on)),
        "retries": int(sum(mm.o.attempts.values())),
        "mission_time_s": (end_t - started) if done and math.isfinite(started) else None,
        "task_time_s": task_times(result.states, float(result.t[-1])),
        "last_state": outcome,
        "sim_s": float(result.t[-1]),
        "duration_s": float(scenario.duration),
        "wall_s": float(wall_s),
    }


def task_times(states: Sequence[tuple[float, str]], end_t: float) -> dict[str, float]:
    """Seconds [s] spent in each task of a run, in the order the tasks came, from its states
    ``[(t, "Task/Command")]`` (each change; the last lasting to ``end_t``): every stretch in one
    of the task's states, its retries, searches and pauses included. States without a task
    (Idle, the end states) and an abort's are left out."""
    out: dict[str, float] = {}
    for (t0, state), nxt in zip(states, [*states[1:], (end_t, "")]):
        task, sep, _ = state.partition("/")
        if sep and task != ABORTING:
            out[task] = out.get(task, 0.0) + (nxt[0] - t0)
    return {k: round(v, 1) for k, v in out.items()}


def last_in_view(scenario, t: np.ndarray, eta: np.ndarray, name: str,
                 until_s: float) -> float | None:
    """How long before ``until_s`` [s] (a collision) the moving obstacle ``name`` was last where
    the front camera sees (the perception emulator reports obstacles from the front zone only,
    :func:`vortex_sim.perception.in_front_zone`, with the scenario's zones), judged at every
    APPROACH_EVERY-th of the poses ``t`` (N,) [s], ``eta`` (N, 6) up to then [s]; None when it
    never was: no rule of the supervisor could act on it."""
    from vortex_common.cameras import CameraZones

    from .perception import in_front_zone
    ob = next(o for o in scenario.world.obstacles if o.name == name)
    zones = scenario.perception.zones if scenario.perception is not None else CameraZones()
    last = None
    for k in range(0, len(t), APPROACH_EVERY):
        tk = float(t[k])
        if tk > until_s:
            break
        if in_front_zone(eta[k], np.asarray(ob.state(tk)[:3])[None, :], zones)[0]:
            last = tk
    return None if last is None else round(until_s - last, 3)


def error_metrics(scenario, exc: BaseException, wall_s: float) -> dict[str, Any]:
    """The row of a mission run that raised (a fault of the code under study, which the study
    records as a failed run and goes on): ``outcome`` names the error."""
    why = " ".join(str(exc).split()) or type(exc).__name__
    return {
        "outcome": f"error: {type(exc).__name__}: {why}", "success": False, "collisions": [],
        "collision_at_s": {}, "touched": [], "closest": {}, "risk_handlings": 0, "retries": 0,
        "collision_last_in_view_s": {}, "task_time_s": {},
        "mission_time_s": None, "last_state": "error", "sim_s": math.nan,
        "duration_s": float(scenario.duration), "wall_s": float(wall_s),
    }


def numeric(m: Mapping[str, Any]) -> dict[str, float | None]:
    """The numbers of a mission row for the study's CSV table."""
    out: dict[str, float | None] = {
        "success": float(m["success"]), "collision": float(bool(m["collisions"])),
        "risk_handlings": float(m["risk_handlings"]), "retries": float(m["retries"]),
        "mission_time_s": m["mission_time_s"], "sim_s": m["sim_s"], "wall_s": m["wall_s"]}
    for c in APPROACH_CLASSES:
        out[f"closest_{c}_m"] = m["closest"].get(c)
    return out


def cause(m: Mapping[str, Any]) -> str:
    """Why a run failed, in a few words."""
    parts = []
    if m["outcome"] != SUCCESS_STATE:
        parts.append(m["outcome"] if m["mission_time_s"] is not None or m["last_state"] == "error"
                     else f"{m['outcome']} (in {m['last_state']})")
    seen = m.get("collision_last_in_view_s", {})
    for name in m["collisions"]:
        t = m["collision_at_s"].get(name)
        text = f"{name} COLLISION" + (f" at {t:.1f} s" if t is not None else "")
        if name in seen:
            text += (", never in the camera's view" if seen[name] is None
                     else f", last in the camera's view {seen[name]:.1f} s before")
        parts.append(text)
    return "; ".join(parts)


def summary(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per preset (in the order they appear): runs, successes, complete (MissionComplete,
    collision or not), runs with a collision, the share of successes, the goal, and the median
    mission time and risk handlings of the complete runs."""
    out = []
    for preset in dict.fromkeys(r["params"]["preset"] for r in rows):
        rs = [r["mission"] for r in rows if r["params"]["preset"] == preset]
        ok = sum(1 for m in rs if m["success"])
        complete = [m for m in rs if m["outcome"] == SUCCESS_STATE]
        times = [m["mission_time_s"] for m in complete if m["mission_time_s"] is not None]
        out.append({"preset": preset, "runs": len(rs), "success": ok,
                    "complete": len(complete),
                    "collided": sum(1 for m in rs if m["collisions"]),
                    "rate": ok / len(rs) if rs else math.nan, "goal": GOALS.get(preset),
                    "median_time_s": float(np.median(times)) if times else None,
                    "median_risk": float(np.median([m["risk_handlings"] for m in rs]))})
    return out


def _class_of(row: Mapping[str, Any], name: str) -> str:
    """The class of the object called ``name`` in a run (obstacles by their name's kind)."""
    for c in APPROACH_CLASSES:
        if name == c or name.startswith(c + "_") or (c == "path_marker" and name.startswith(c)):
            return c
    return "obstacles" if name in ("diver", "rov") or name.startswith("obstacle") else name


def run_stem(label: str) -> str:
    """The file stem of a run's label (vortex_sim.study.RunSpec.stem's rule)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in label)


def commands(study: str, experiment: str, label: str, out: str) -> tuple[str, str]:
    """The two commands that repeat a run: in-process (vortex-study --run) and in SIL
    (vortex-sil on the scenario file the study wrote for it, which the first command also
    writes)."""
    return (f"vortex-study {study} --run '{label}'",
            f"vortex-sil --scenario {out}/runs/{experiment}/{run_stem(label)}.yaml")


def task_time_table(rows: Sequence[Mapping[str, Any]], presets: Sequence[str]) -> list[str]:
    """The lines of a table of where a mission's time goes: per task (in the mission's order)
    and preset, the median time in it over the runs that ended MissionComplete [s] (rows
    without task times, of a study run before they were recorded, are left out; no such
    rows: no table)."""
    done = [r for r in rows if r["mission"]["outcome"] == SUCCESS_STATE
            and r["mission"].get("task_time_s")]
    if not done:
        return []
    tasks = list(dict.fromkeys(k for r in done for k in r["mission"]["task_time_s"]))
    L = ["Where the time goes: the median time in each task [s] over the runs that ended "
         "`MissionComplete`, and the slowest (its retries, searches and pauses included):", "",
         "| task | " + " | ".join(f"{p} median | {p} slowest" for p in presets) + " |",
         "|---|" + "---|---|" * len(presets)]
    for task in tasks:
        cells = []
        for p in presets:
            ts = [r["mission"]["task_time_s"].get(task, 0.0) for r in done
                  if r["params"]["preset"] == p]
            cells += [f"{np.median(ts):.0f}", f"{max(ts):.0f}"] if ts else ["-", "-"]
        L.append(f"| {task} | " + " | ".join(cells) + " |")
    return L + [""]


def document_section(rows: Sequence[Mapping[str, Any]], study: str, out: str,
                     timing: Sequence[str] = ()) -> str:
    """The "## The mission study" section of docs/results.md: how it was run, the table of
    success rates per preset against the goal, the wall times, and every failed run with its
    cause and the commands that repeat it."""
    s = summary(rows)
    n = len(rows)
    courses = sorted({r["params"]["course"] for r in rows})
    L = ["## The mission study", "",
         f"`vortex-study {study}` (`config/studies/{study}.yaml`): the RoboSub 2019 mission "
         f"(`config/missions/robosub_2019.yaml`) on {len(courses)} random courses (seeds "
         f"{courses[0]}-{courses[-1]}, `vortex-world generate`), under each perception preset "
         "(`none`, `realistic`, `harsh`; docs/perception.md, \"Perception presets\"; the perception's seed "
         "is the course's) and both coin flips: "
         f"{n} runs, each in the in-process mission loop (deterministic), for at most "
         f"{max(r['mission']['duration_s'] for r in rows):g} s of sim time. A run succeeds "
         "when the mission ends `MissionComplete` and the hull reached nothing it was not meant "
         "to (the buoy it touches is a touch, anything else a collision: "
         "`vortex_sim.world.hull_clearances`, every fifth pose).", "",
         "Goal: **100 % none, >= 95 % realistic, >= 80 % harsh, no collision in any run.**", "",
         "| preset | runs | success | complete | with a collision | goal | median mission time [s] | median risk handlings |",
         "|---|---|---|---|---|---|---|---|"]
    for p in s:
        goal = f">= {100 * p['goal']:.0f} %" if p["goal"] is not None else "-"
        met = p["goal"] is not None and p["rate"] >= p["goal"] and p["collided"] == 0
        med = "-" if p["median_time_s"] is None else f"{p['median_time_s']:.0f}"
        L.append(f"| {p['preset']} | {p['runs']} | **{100 * p['rate']:.0f} %** ({p['success']}) | "
                 f"{p['complete']} | {p['collided']} | {goal} {'(met)' if met else '(not met)'} | "
                 f"{med} | {p['median_risk']:.0f} |")
    L.append("")
    # (a run that raised has no sim time: it counts in neither sum)
    timed = [r["mission"] for r in rows if math.isfinite(r["mission"]["sim_s"])
             and math.isfinite(r["mission"]["wall_s"])]
    serial = sum(m["wall_s"] for m in timed)
    sim = sum(m["sim_s"] for m in timed)
    L += list(timing)
    if serial > 0.0:
        L.append(f"- the runs' own wall times add up to {serial / 60:.1f} min for "
                 f"{sim / 3600:.1f} h of sim time ({sim / serial:.0f}x real time a run; "
                 "one after the other, as `--jobs 1` runs them, under the same load)")
    L.append("")
    # what the failures were: runs with a collision per class of object, runs that did not end
    # by the task they were in, per preset
    presets = [p["preset"] for p in s]
    hit: dict[str, dict[str, int]] = {}
    stuck: dict[str, dict[str, int]] = {}
    # runs hit by a moving obstacle that was never in the camera's view / that was before
    unseen: dict[str, dict[str, int]] = {}
    for r in rows:
        m, pr = r["mission"], r["params"]["preset"]
        for c in {_class_of(r, n) for n in m["collisions"]}:
            hit.setdefault(c, {}).setdefault(pr, 0)
            hit[c][pr] += 1
        seen = m.get("collision_last_in_view_s", {})
        for k in {"never" if v is None else "before" for v in seen.values()}:
            unseen.setdefault(k, {}).setdefault(pr, 0)
            unseen[k][pr] += 1
        if m["outcome"] != SUCCESS_STATE:
            if m["mission_time_s"] is None:
                task = m["last_state"].split("/")[0]
            else:                                  # "MissionFailed: EnterGate: timed out ..."
                task = ": ".join(m["outcome"].split(": ")[:2])
            stuck.setdefault(task, {}).setdefault(pr, 0)
            stuck[task][pr] += 1
    if hit or stuck:
        L += ["Runs by what went wrong (a run can count in several rows):", "",
              "| what | " + " | ".join(presets) + " |", "|---|" + "---|" * len(presets)]
        for c, d in sorted(hit.items()):
            L.append(f"| collision with the {c} | " + " | ".join(str(d.get(p, 0)) for p in presets) + " |")
        for k, what in (("never", "never in the camera's view"),
                        ("before", "in the camera's view before")):
            if k in unseen:
                L.append(f"| hit by a moving obstacle {what} | "
                         + " | ".join(str(unseen[k].get(p, 0)) for p in presets) + " |")
        for t, d in sorted(stuck.items()):
            what = f"ended {t}" if t.startswith("Mission") else f"not finished, in {t}"
            L.append(f"| {what} | " + " | ".join(str(d.get(p, 0)) for p in presets) + " |")
        L.append("")
    L += task_time_table(rows, presets)
    failed = [r for r in rows if not r["mission"]["success"]]
    causes: dict[str, int] = {}
    for r in failed:
        m = r["mission"]
        key = ("collision" if m["collisions"] else "") + (
            (" + " if m["collisions"] and m["outcome"] != SUCCESS_STATE else "")
            + (m["outcome"].split(":")[0] if m["outcome"] != SUCCESS_STATE else ""))
        causes[key] = causes.get(key, 0) + 1
    if failed:
        L += [f"{len(failed)} of {n} runs failed: "
              + ", ".join(f"{k} {v}" for k, v in sorted(causes.items(), key=lambda kv: -kv[1]))
              + ". Each, with the commands that repeat it in-process and in SIL (the SIL "
              "command's scenario file is written by the study, or by the in-process command):",
              "", "| course | preset | flip | cause | in-process | SIL |", "|---|---|---|---|---|---|"]
        for r in failed:
            p, m = r["params"], r["mission"]
            a, b = commands(study, r["experiment"], r["label"], out)
            L.append(f"| {p['course']} | {p['preset']} | {p['coin_flip']} | {cause(m)} | "
                     f"`{a}` | `{b}` |")
        L.append("")
    else:
        L += ["No run failed.", ""]
    return "\n".join(L) + "\n"
