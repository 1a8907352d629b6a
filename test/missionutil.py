"""Independent checks of a mission's outcome against the world's ground truth, shared by the
in-process (test_mission_loop.py) and SIL (test_supervisor_sil.py) tests: through which gate
section the vehicle went, which buoy it touched, how it behaved near the obstacles. And what
the SIL tests do to a running mission from outside once its objective store says a state:
stop, damage, kill (:func:`when_store_says`)."""
from __future__ import annotations

import json
import math
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from vortex_sim.shapes import load_hull
from vortex_sim.world import World, hull_clearances


def gate_sections(world: World) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{'small': (a, b), 'large': (a, b)}: the posts (2,) bounding each section, from the
    world's gate posts sorted along the gate."""
    gate = world.objects_of("gate")[0]
    posts = np.asarray(gate.refs)[:, :2]
    axis = np.array([-math.sin(gate.yaw), math.cos(gate.yaw)])
    p = posts[np.argsort(posts @ axis)]
    gaps = [(p[0], p[1]), (p[1], p[2])]
    widths = [np.linalg.norm(b - a) for a, b in gaps]
    k = int(np.argmin(widths))
    return {"small": gaps[k], "large": gaps[1 - k]}


def gate_crossing(world: World, eta: np.ndarray) -> np.ndarray | None:
    """Where (2,) the track first crosses the line through the gate's posts, None if never."""
    gate = world.objects_of("gate")[0]
    n = np.array([math.cos(gate.yaw), math.sin(gate.yaw)])
    side = (eta[:, :2] - gate.position[:2]) @ n
    k = np.flatnonzero(np.sign(side[1:]) != np.sign(side[:-1]))
    if not k.size:
        return None
    i = int(k[0])
    f = side[i] / (side[i] - side[i + 1])
    return eta[i, :2] + f * (eta[i + 1, :2] - eta[i, :2])


def passed_through(world: World, eta: np.ndarray, section: str) -> bool:
    """Whether the track crossed the gate line between the two posts of ``section``, with the
    hull clear of both."""
    x = gate_crossing(world, eta)
    if x is None:
        return False
    a, b = gate_sections(world)[section]
    ab = b - a
    u = float((x - a) @ ab / (ab @ ab))
    margin = load_hull().radius / float(np.linalg.norm(ab))
    return margin < u < 1.0 - margin


def left_buoy(world: World, viewpoint: np.ndarray) -> str:
    """The name of the buoy on the left (port) as seen from ``viewpoint`` (2,) looking at the
    middle of the buoys (NED: port is counter-clockwise seen from above)."""
    buoys = world.objects_of("buoy")
    pts = np.array([b.position[:2] for b in buoys])
    look = pts.mean(axis=0) - viewpoint
    cross = look[0] * (pts[:, 1] - viewpoint[1]) - look[1] * (pts[:, 0] - viewpoint[0])
    return buoys[int(np.argmin(cross))].name          # cross < 0: to port


def approaches(world: World, t: np.ndarray, eta: np.ndarray, every: int = 5) -> dict:
    """{name: Approach} of the hull to every object and obstacle (every ``every``-th pose)."""
    return {a.name: a for a in hull_clearances(world, load_hull(), t[::every], eta[::every])}


def in_zone(eta: np.ndarray, obstacles: np.ndarray, distance: float = 2.0,
            half_angle_deg: float = 20.0) -> bool:
    """Whether any obstacle (k, >= 3) is within ``distance`` and +-``half_angle_deg`` of the
    surge axis of the pose ``eta`` (6,): computed in the body frame, independently of the
    supervisor's geometry."""
    c, s = math.cos(eta[5]), math.sin(eta[5])
    for o in np.atleast_2d(obstacles):
        dx, dy, dz = o[0] - eta[0], o[1] - eta[1], o[2] - eta[2]
        bx, by = c * dx + s * dy, -s * dx + c * dy
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        if r <= distance and abs(math.degrees(math.atan2(by, bx))) <= half_angle_deg:
            return True
    return False


@dataclass
class GaveWay:
    """How the vehicle met an obstacle's straight lane (:func:`gave_way`)."""
    crossed_t: float        # when the vehicle's centre crossed the obstacle's line [s]
    behind_m: float         # how far the obstacle was past the crossing point then [m]
    held_s: float           # the longest hold (speed < 0.05 m/s) in the 40 s before [s]


def gave_way(obstacle, t: np.ndarray, eta: np.ndarray, nu: np.ndarray) -> GaveWay | None:
    """Where the vehicle's track (t (n,), eta (n, 6), nu (n, 6)) first crossed the line of a
    one-leg ``obstacle`` (two waypoints, no loop), from the truth alone: when, how far the
    obstacle was past that point along its way (negative: not there yet), and how long the
    vehicle held still before. None if the track never crossed the leg."""
    a, b = obstacle.waypoints[0], obstacle.waypoints[-1]
    u = (b - a) / np.linalg.norm(b - a)
    side = (eta[:, 0] - a[0]) * u[1] - (eta[:, 1] - a[1]) * u[0]
    along = (eta[:, :2] - a) @ u
    for k in np.flatnonzero(np.sign(side[1:]) != np.sign(side[:-1])):
        if 0.0 <= along[k] <= np.linalg.norm(b - a):
            s_obstacle = float((obstacle.state(t[k])[:2] - a) @ u)
            before = (t >= t[k] - 40.0) & (t <= t[k])
            still = np.hypot(nu[:, 0], nu[:, 1]) < 0.05
            longest = run = 0.0
            for j in np.flatnonzero(before):
                run = run + (t[j] - t[j - 1]) if still[j] and j > 0 and still[j - 1] else 0.0
                longest = max(longest, run)
            return GaveWay(float(t[k]), s_obstacle - float(along[k]), longest)
    return None


# ----------------------------------------------------------------------------- from outside
def when_store_says(predicate: Callable[[dict], bool], act: Callable[[Path, int], Any],
                    timeout_s: float = 300.0, poll_s: float = 0.05):
    """A ``kill_when`` of a SIL mission run (test_supervisor_sil.Mission): once the run's
    objective store (its JSON, read as written) satisfies ``predicate``, ``act(store path,
    domain)``; returns what ``act`` returns (None: the store never said it, or the run ended)."""
    def when(proc, tmp: Path, domain: int):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and proc.poll() is None:
            for store in tmp.glob("vortex-sil-*/objective.json"):
                try:
                    objective = json.loads(store.read_text())
                except (OSError, ValueError):
                    continue                    # (being replaced, or damaged by the test)
                if isinstance(objective, dict) and predicate(objective):
                    return act(store, domain)
            time.sleep(poll_s)
        return None
    return when


def state_is(state: str) -> Callable[[dict], bool]:
    """A :func:`when_store_says` predicate: the store's state is ``state``."""
    return lambda objective: objective.get("state") == state


def node_pids(domain: int, executable: str) -> list[int]:
    """The pids of the run's processes of node ``executable`` (e.g. vortex-mission-manager)."""
    from rosutil import processes_in_domain
    return [pid for pid, cmd in processes_in_domain(domain) if executable in cmd]


def send(pids: list[int], sig: int) -> None:
    for pid in pids:
        os.kill(pid, sig)


def signal_node(executable: str, sig: int = signal.SIGKILL) -> Callable[[Path, int], list[int]]:
    """A :func:`when_store_says` act: send ``sig`` to the node's processes; returns their pids."""
    def act(_store: Path, domain: int) -> list[int]:
        pids = node_pids(domain, executable)
        send(pids, sig)
        return pids
    return act


def edited_mission(tmp: Path, **task_changes) -> dict:
    """test/scenarios/mission_short.yaml's mapping, with its mission file written to ``tmp``
    with the tasks edited (task name -> fields); write the mapping beside it to run it."""
    import yaml
    scenarios = Path(__file__).parent / "scenarios"
    m = yaml.safe_load((scenarios / "short_mission.yaml").read_text())
    for t in m["tasks"]:
        t.update(task_changes.get(t.get("name", t["task"]), {}))
    (tmp / "short_mission.yaml").write_text(yaml.safe_dump(m))
    return yaml.safe_load((scenarios / "mission_short.yaml").read_text())
