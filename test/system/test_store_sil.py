"""A mission manager that cannot crash-loop on its objective store (issue 19, item 3), in SIL: the
store damaged mid-mission (bytes overwritten, or its folder made unwritable), then the mission
manager killed. The respawned one never exits: an unreadable store is set aside and the mission
ends safely (hold, surface, 'MissionFailed: <reason naming the file>'); an unwritable one is
resumed from and the mission goes on, unpersisted. Both are on /diagnostics (recorded) and in
the node's log. The other ways a store is unreadable (cut in half, a field of the wrong type, a
folder in its place) take the same path from the store's reason on: each reason is checked
against the store itself in test_objective.py."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from mcap_ros2.reader import read_ros2_messages

import test_supervisor_sil as sup
from rosutil import domain_for, processes_in_domain
from vortex_msgs_py import contract as C

#: The stored state at which an unwritable store's folder is made so (the second task: the gate
#: is behind, so resuming shows in the states); an unreadable store is damaged in the first
#: task (the mission ends there either way).
RESUME_AT = "PathMarker_FollowPath"
DAMAGE_AT = "EnterGate_FollowPath"
#: What the checks read (a lighter recorder than every topic of ten processes): --topics ...
TOPICS = [*sup.CHECKED, C.DIAGNOSTICS.name]


def overwrite(p: Path) -> None:
    data = bytearray(p.read_bytes())
    data[10:40] = b"\xff" * 30
    p.write_bytes(bytes(data))


def chattr(path: Path, flag: str) -> bool:
    try:
        return subprocess.run(["chattr", flag, str(path)], capture_output=True).returncode == 0
    except OSError:
        return False


def unwritable(p: Path) -> None:
    """The store's folder made immutable (root ignores permission bits; not the immutable
    flag): the store reads, nothing can be created there."""
    assert chattr(p.parent, "+i")


def damage_then_kill(damage, at: str):
    """A ``kill_when``: once the store says ``at``, stop the mission manager (so that it
    cannot write the store again), damage the store, then kill it; returns the store."""
    def kill(proc, tmp: Path, domain: int):
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            for store in tmp.glob("vortex-sil-*/objective.json"):
                try:
                    now = json.loads(store.read_text())["state"]
                except (OSError, ValueError, KeyError):
                    continue
                if now == at:
                    pids = [pid for pid, cmd in processes_in_domain(domain)
                            if "vortex-mission-manager" in cmd]
                    for pid in pids:
                        os.kill(pid, signal.SIGSTOP)
                    damage(store)
                    for pid in pids:
                        os.kill(pid, signal.SIGKILL)
                    return store
            time.sleep(0.05)
        return None
    return kill


def diagnostics(bag: Path, name: str = "mission_manager") -> list[str]:
    """The messages of the node's /diagnostics statuses in the bag, in order."""
    out = []
    for m in read_ros2_messages(str(bag), topics=["/diagnostics"]):
        out += [s.message for s in m.ros_msg.status if s.name.endswith(name)]
    return out


def run(tmp_path: Path, damage, at: str) -> tuple[sup.Mission, Path]:
    try:
        r = sup.Mission(sup.SCENARIOS / "mission_short.yaml", tmp_path,
                        domain_for(f"store::{damage.__name__}"), "--processes", *TOPICS,
                        kill_when=damage_then_kill(damage, at))
    finally:
        for d in tmp_path.glob("vortex-sil-*"):
            chattr(d, "-i")
    assert r.killed is not None, r.stderr[-2000:]
    return r, r.killed


def test_an_unreadable_store_is_set_aside_and_the_mission_ends_safely(tmp_path):
    why = "not text"
    r, store = run(tmp_path, overwrite, DAMAGE_AT)
    assert r.returncode == 5, r.stdout[-2000:] + r.stderr[-2000:]
    # respawned once, and never again: no crash loop
    assert r.stdout.count("respawned: mission_manager") == 1, r.stdout
    assert "respawned: mission_manager (exit code -9)" in r.stdout
    final = r.states[-1]
    assert r.states[-3:-1] == ["Aborting/Hold", "Aborting/Surface"], r.states[-4:]
    assert final.startswith("MissionFailed: objective store ") and str(store) in final, final
    assert why in final and "set aside as objective.json.unreadable-" in final, final
    aside = [p for p in store.parent.iterdir() if p.name.startswith("objective.json.unreadable-")]
    assert len(aside) == 1                                    # kept for a post mortem
    assert r.eta[-1][2] < 0.2                                 # at the surface (within 0.15 m)
    assert any(str(store) in m and why in m for m in diagnostics(r.bag)), r.log()
    assert r.left == []


def test_an_unwritable_store_is_resumed_from_and_the_mission_goes_on(tmp_path):
    probe = tmp_path / "probe"
    probe.mkdir()
    if not chattr(probe, "+i"):
        pytest.skip("no chattr +i here (the immutable flag makes a folder unwritable for root)")
    chattr(probe, "-i")
    r, store = run(tmp_path, unwritable, RESUME_AT)
    sup.check_complete(r)
    assert r.stdout.count("respawned: mission_manager") == 1, r.stdout
    # went on where it was: every state in the mission's order, none from before again (a
    # re-plan of the task it resumed in repeats that task's GeneratePath: the respawned
    # manager's first odometry may come after its health's odometry_stale, a hold)
    assert list(dict.fromkeys(r.states)) == sup.expected_states(r.scenario), r.log()
    found = [m for m in diagnostics(r.bag) if str(store) in m and "not persisted" in m]
    assert found and "not writable" in found[-1], r.log()
