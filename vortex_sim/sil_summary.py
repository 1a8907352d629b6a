"""The summary of a vortex-sil run: what it prints, the recorder's losses and the latency across the
control chain, from the per-node counters of the run directory."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

if TYPE_CHECKING:
    from .scenario import Scenario
    from .world import Approach

PROG = "vortex-sil"   #: the launcher's name, in what it prints


@dataclass
class SilResult:
    """Outcome of a run: exit code; failed node (None if none) and why; per-node stats;
    the bag; wall time [s]; the run directory (logs, params, stats)."""

    exit_code: int
    failed: str | None
    reason: str
    stats: dict[str, dict[str, Any]]
    bag: Path | None
    wall_s: float
    run_dir: Path
    killed: list[str] = field(default_factory=list)
    respawned: list[str] = field(default_factory=list)


#: The latency statistics leave out the start-up of a run (sim time before this) [ns].
STEADY_AFTER_NS = 1_000_000_000


def chain_latency_us(result: SilResult) -> dict[str, float] | None:
    """Odometry published by the simulator -> thruster forces published by the allocator for
    it, per step, from both nodes' CLOCK_MONOTONIC time stamps (one clock for every process of
    the machine): n, median, p99, max [us], from 1 s of sim time on (the first odometry waits
    for the path and the control mode). None without both records."""
    import numpy as np
    sent = dict(map(tuple, result.stats.get("simulator", {}).get("odometry_times", [])))
    cmds = result.stats.get("thrust_allocator", {}).get("command_times", [])
    lat = [(pub - sent[t]) / 1e3 for t, pub in cmds if t in sent and t >= STEADY_AFTER_NS]
    if not lat:
        return None
    a = np.array(lat)
    return {"n": int(a.size), "median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max())}


def recorder_losses(result: SilResult) -> dict[str, tuple[int, int]]:
    """Per recorded topic: (published by the graph, recorded). Equal counts mean nothing lost."""
    rec = result.stats.get("recorder", {}).get("recorded", {})
    published: dict[str, int] = {}
    for name, st in result.stats.items():
        if name == "recorder":
            continue
        for topic, n in st.get("published", {}).items():
            published[topic] = published.get(topic, 0) + n
    return {t: (published.get(t, 0), rec.get(t, 0)) for t in sorted(set(rec) | set(published))
            if t in rec}


#: The control chain in the order a step travels it: node, what it answers each step with.
CHAIN = (("guidance", "/guidance/reference"), ("controller", "/control/wrench"),
         ("thrust_allocator", "/thrusters/forces"))


def blame_stall(stats: dict, sim: dict, stopped: set[str], nodes: Sequence[str]
                ) -> tuple[str, str]:
    """(node, why) of a stalled lockstep: the first node of the chain that did not answer the
    step the simulator was waiting for, from each node's last answered stamp (its counters)
    and the processes found stopped. The simulator itself is blamed only when every node
    answered (the forces were lost on the way back)."""
    t = sim.get("last_sent_ns")
    at = f"t = {t / 1e9:.2f} s" if t is not None else "the first step"
    for node, topic in CHAIN:
        if node not in nodes:
            continue
        if node in stopped:
            return node, (f"the {node} did not answer the step at {at}: its process is stopped "
                          "(state T: SIGSTOP, or a debugger)")
        st = stats.get(node)
        if st is None:
            return node, f"the {node} did not answer the step at {at} and left no counters"
        last = st.get("last_answered_ns")
        if t is None or last is None or last < t:
            had = "nothing" if last is None else f"t = {last / 1e9:.2f} s"
            return node, (f"the {node} did not answer the step at {at} (its last {topic}: "
                          f"{had})")
    return "simulator", (f"every node answered the step at {at}; the thruster forces did not "
                         "reach the simulator")


def run_problems(result: SilResult, lockstep: bool, expected: Sequence[str]) -> list[str]:
    """What makes a run that ended normally incomplete, as sentences (empty: it is whole).

    The recorder must have recorded every message the graph published on each topic it
    records; every node must have left its counters; in lockstep every node of the chain must
    have answered every step the simulator took, and the allocator's watchdog must never have
    answered one with zeros."""
    out = []
    missing = [n for n in expected if n not in result.stats]
    if missing:
        out.append(f"no counters from {', '.join(missing)}")
    if result.bag is not None and "recorder" in result.stats:
        short = [f"{t} {r} of {p}" for t, (p, r) in recorder_losses(result).items() if r < p]
        if short:
            out.append("the bag lacks messages the graph published (recorded of published: "
                       + ", ".join(short) + ")")
    sim = result.stats.get("simulator", {})
    steps = sim.get("steps")
    # a scenario's odometry outage withholds steps on purpose: nothing can answer those, and
    # the allocator's watchdog is meant to zero the thrust meanwhile
    withheld = sim.get("steps_without_odometry", 0)
    if lockstep and steps is not None:
        steps -= withheld
        for node, _topic in CHAIN:
            st = result.stats.get(node)
            if st is not None and st.get("answered", steps) < steps:
                out.append(f"the {node} answered {st['answered']} of {steps} steps")
        trips = result.stats.get("thrust_allocator", {}).get("watchdog_trips", 0)
        if trips and not withheld:
            out.append(f"the thrust allocator's watchdog commanded zero thrust {trips} times "
                       "(wrenches went missing)")
    return out
def unmeant_contacts(approaches: list[Approach],
                     touch_windows: list[tuple[float, float]] | None) -> list[Approach]:
    """The objects and obstacles the hull reached without being meant to, in time order.

    Meant is only the touch of a TouchBuoys task: in each of ``touch_windows`` (the times
    [s] the mission spent in such a task, :meth:`~.bag_metrics.MissionRun.task_windows`) the
    first buoy reached. Everything else reached counts: a second buoy, a buoy outside the task,
    and, without a mission (``touch_windows`` None: the old rule), anything not touchable."""
    reached = [a for a in approaches if a.reached_at is not None]
    if touch_windows is None:
        return sorted((a for a in reached if a.collision), key=lambda a: a.reached_at)
    meant = set()
    for t0, t1 in touch_windows:
        first = min((a for a in reached if a.touchable and t0 <= a.reached_at <= t1),
                    key=lambda a: a.reached_at, default=None)
        if first is not None:
            meant.add(first.name)
    return sorted((a for a in reached if a.name not in meant), key=lambda a: a.reached_at)


def approaches_json(approaches: list[Approach],
                    unmeant: list[Approach] | None = None) -> dict[str, dict]:
    """The closest approaches as JSON: name -> class, distance [m], time [s], touched,
    collision (reached and not meant to be: ``unmeant``, default :attr:`Approach.collision`),
    reached_at [s] or null."""
    hit = {a.name for a in (unmeant_contacts(approaches, None) if unmeant is None else unmeant)}
    return {a.name: {"class": a.cls, "distance_m": round(a.distance, 4), "t_s": round(a.t, 3),
                     "touched": a.touched and a.name not in hit, "collision": a.name in hit,
                     "reached_at_s": a.reached_at}
            for a in approaches}


def format_approaches(approaches: list[Approach],
                      unmeant: list[Approach] | None = None) -> list[str]:
    """Lines of the summary: the hull's closest approach to each object and obstacle; a
    reached object is ``touched`` when it was meant to be, a ``COLLISION`` when it is one of
    ``unmeant`` (default: :attr:`Approach.collision`)."""
    hits = unmeant_contacts(approaches, None) if unmeant is None else unmeant
    hit = {a.name for a in hits}
    lines = ["  closest approach of the hull (m, at s):"]
    row = []
    for a in approaches:
        if a.name in hit:
            what = f"COLLISION at {a.reached_at:.1f} s"
        elif a.reached_at is not None:
            what = f"touched at {a.reached_at:.1f} s"
        else:
            what = f"{a.distance:.2f} at {a.t:.1f}"
        row.append(f"{a.name} {what}")
    for k in range(0, len(row), 3):
        lines.append("    " + ", ".join(row[k:k + 3]))
    names = ", ".join(a.name for a in hits)
    lines.append(f"  collision: {'yes, with ' + names if hits else 'none'}")
    return lines


def format_mission(mission) -> list[str]:
    """Lines of the summary of a mission run (a :class:`~.bag_metrics.MissionRun`)."""
    if not mission.states:
        return ["  mission: no mission state recorded"]
    t_end = mission.states[-1][0]
    started = next((t for t, s in mission.states if s != "Idle"), t_end)
    tasks = []
    for _, s in mission.states:
        task = s.split("/", 1)[0]
        if "/" in s and task != "Aborting" and (not tasks or tasks[-1] != task):
            tasks.append(task)
    retries = sum(1 for a, b in zip(mission.states, mission.states[1:])
                  if a[1] != b[1] and a[1].split("/")[0] == b[1].split("/")[0]
                  and b[1].endswith("/SetDepth"))
    lines = [f"  mission: {mission.outcome} at t = {t_end:.1f} s ({t_end - started:.1f} s after "
             f"the start); {len(tasks)} tasks entered, {retries} retried"]
    windows = mission.risk_windows()
    if windows:
        spans = ", ".join(f"{a:.1f}-{b:.1f} s" for a, b in windows)
        lines.append(f"  risk handling (RISK_DP): {len(windows)} time(s), {spans}")
    return lines


def format_summary(scenario: Scenario, result: SilResult, metrics: dict[str, float] | None,
                   composed: bool, real_time: bool, approaches: list[Approach] | None = None,
                   mission=None, unmeant: list[Approach] | None = None) -> str:
    """The human-readable summary vortex-sil prints."""
    sim = result.stats.get("simulator", {})
    how = "composed (one process)" if composed else f"{len(result.stats) or '?'} processes"
    pace = "real time" if real_time else "lockstep"
    lines = [f"{PROG}: {scenario.name}: {how}, {pace}"]
    if sim:
        rtf = sim.get("real_time_factor")
        lines.append(f"  simulated {sim.get('sim_time_s', 0):.1f} s in {sim.get('wall_time_s', 0):.1f} s"
                     + (f" ({rtf:.1f}x real time)" if rtf else "") + f", {sim.get('steps', 0)} steps")
        lat, chain = sim.get("latency_us"), chain_latency_us(result)
        if chain and real_time:
            lines.append(f"  odometry -> thruster command latency: median {chain['median']:.0f} us, "
                         f"p99 {chain['p99']:.0f} us (published by the simulator -> by the "
                         f"allocator)")
        if lat and real_time:
            lines.append(f"  round trip to the simulator:          median {lat['median']:.0f} us, "
                         f"p99 {lat['p99']:.0f} us")
    for t, what in sim.get("thruster_faults", []):
        lines.append(f"  thruster fault: {what}")
    for t_ns, j in result.stats.get("thrust_allocator", {}).get("detections", []):
        lines.append(f"  failure detector: thruster {j} failed, found at {t_ns / 1e9:.2f} s")
    losses = recorder_losses(result)
    if result.bag is not None and losses:
        total = sum(r for _, r in losses.values())
        lost = sum(max(p - r, 0) for p, r in losses.values())
        lines.append(f"  bag {result.bag}: {len(losses)} topics, {total} messages, {lost} lost")
    if metrics:
        m = metrics
        lines += [
            f"  cross-track error   max {m['cross_track_max_m']:.3f} m, rms {m['cross_track_rms_m']:.3f} m",
            f"  along-track error   max {m['along_track_max_m']:.3f} m",
            f"  heading error       max {m['heading_error_max_deg']:.1f} deg, "
            f"rms {m['heading_error_rms_deg']:.1f} deg",
            f"  depth error         max {m['depth_error_max_m']:.3f} m",
            (f"  path finished after {m['duration_s']:.1f} s; final position error "
             f"{m['final_position_error_m']:.3f} m" if math.isfinite(m["duration_s"]) else
             f"  path not finished when the run stopped; position error to the last waypoint "
             f"{m['final_position_error_m']:.3f} m"),
            f"  largest thruster command {m['max_thruster_force_N']:.1f} N, saturated "
            f"{100 * m['saturated_fraction']:.1f} % of steps",
        ]
    if mission is not None:
        lines += format_mission(mission)
    if result.respawned:
        lines.append(f"  respawned: {', '.join(result.respawned)}")
    if approaches:
        lines += format_approaches(approaches, unmeant)
    return "\n".join(lines)
