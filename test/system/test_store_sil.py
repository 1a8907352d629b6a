"""A mission manager that cannot crash-loop on its objective store (issue 19, item 3), in SIL. One
run of mission_short takes every damage in turn, each followed by killing the mission manager:
bytes overwritten in the first task, then, each time the respawned one's abort is under way, the
store cut in half, a field of the wrong type, a folder in its place, and last its folder made
unwritable. Each respawned mission manager never exits by itself: an unreadable store is set
aside (renamed, logged, on /diagnostics) and the mission ends safely (hold, surface) with the
reason, naming the file, in the mission state; the unwritable one is resumed from and the
mission goes on, unpersisted (reported naming the file)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest
from mcap_ros2.reader import read_ros2_messages

import test_supervisor_sil as sup
from missionutil import node_pids, send, when_store_says
from rosutil import domain_for
from vortex_msgs_py import contract as C
from vortex_msgs_py.convert import mission_state_parts

pytestmark = [pytest.mark.sil, pytest.mark.ros, pytest.mark.slow]

#: The first damage in a task of the mission (it ends there: the store held a mission in
#: progress); the others once the respawned manager's abort holds (its store again; the hold
#: lasts the mission's abort_hold_s, 3 s, the surfacing may be over at once near the surface).
FIRST_AT = "EnterGate_FollowPath"
ABORTING = ("Aborting_Hold",)
#: How long a respawned manager runs in its hold before the next damage [s wall], after a
#: listener of the test's own has heard its reason on the mission state and /diagnostics. What
#: the managers said is checked in what the listener heard as well as in the bag: a manager
#: that lives 1-2 s can be killed before the recorder has discovered it (three of four
#: managers' reasons were missing from a bag on an idle machine; with this listener, one of
#: six runs still lost one), and what the recorder keeps is test_recorder.py's matter.
REPORT_S = 0.3
#: How long to wait for the listener to hear a respawned manager's reason [s wall].
HEAR_S = 10.0
#: What the checks read (a lighter recorder than every topic of ten processes): --topics ...
TOPICS = [*sup.CHECKED, C.DIAGNOSTICS.name]
MM = "vortex-mission-manager"


def overwrite(p: Path) -> None:
    data = bytearray(p.read_bytes())
    data[10:40] = b"\xff" * 30
    p.write_bytes(bytes(data))


def cut_in_half(p: Path) -> None:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def wrong_type(p: Path) -> None:
    data = json.loads(p.read_text())
    data["targets"] = "the gate"
    p.write_text(json.dumps(data))


def folder_in_place(p: Path) -> None:
    p.unlink()
    p.mkdir()


def chattr(path: Path, flag: str) -> bool:
    try:
        return subprocess.run(["chattr", flag, str(path)], capture_output=True).returncode == 0
    except OSError:
        return False


def unwritable(p: Path) -> None:
    """The store's folder made immutable (root ignores permission bits; not the immutable
    flag): the store reads, nothing can be created there."""
    assert chattr(p.parent, "+i")


#: Each unreadable damage and what the store says of it (objective.py; test_objective.py checks
#: each against the store itself).
UNREADABLE = [(overwrite, "not text"), (cut_in_half, "not valid JSON"),
              (wrong_type, "targets: expected list[list[float]]"),
              (folder_in_place, "Is a directory")]


def set_aside(folder: Path) -> list[Path]:
    return sorted(folder.glob("objective.json.unreadable-*"))


#: The listener's process: subscribes in domain argv[1] and prints each mission state text and
#: each mission manager /diagnostics message, one "<where>\t<text>" line each.
LISTENER = r"""# vortex-test-helper (rosutil.NOT_ROS): not one of the run's processes
import sys, rclpy
from rclpy.executors import ExternalShutdownException
from vortex_msgs_py import contract as C
rclpy.init(domain_id=int(sys.argv[1]))   # (rclpy's SIGINT handler: spin ends at once)
node = rclpy.create_node("store_listener")
def say(where, texts):
    for t in texts:
        print(where + "\t" + t.replace("\n", " "), flush=True)
node.create_subscription(C.MISSION_STATE.msg_type, C.MISSION_STATE.name,
                         lambda m: say("state", [m.data]), C.MISSION_STATE.qos)
node.create_subscription(C.DIAGNOSTICS.msg_type, C.DIAGNOSTICS.name,
                         lambda m: say("diagnostics", [s.message for s in m.status
                                                       if s.name.endswith("mission_manager")]),
                         C.DIAGNOSTICS.qos)
print("ready", flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


class Listener:
    """A process of the test's own in the run's domain that keeps every mission state text and
    every mission manager /diagnostics message it hears. (A process, not a node of the test
    process: a Fast DDS participant can deadlock while the participants of killed processes
    are removed (eProsima/Fast-DDS#6502); a process can be killed, and a deadlock then costs
    its messages, not a test that waits for ever.)"""

    def __init__(self, domain: int) -> None:
        self.heard: dict[str, list[str]] = {"state": [], "diagnostics": []}
        self._lock = threading.Lock()
        # (the run's domain by argument, the environment the test's: scripts/test's
        # ROS_DOMAIN_ID may be the run's, and the script's first line keeps it out of the
        # run's processes either way)
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        self._err = tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen([sys.executable, "-c", LISTENER, str(domain)], env=env,
                                     stdout=subprocess.PIPE, stderr=self._err, text=True)
        self.ready = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()
        if not self.ready.wait(60.0):
            self._err.seek(0)
            why = self._err.read()[-2000:]
            self.close()
            raise AssertionError(f"the listener did not start: {why}")

    def _read(self) -> None:
        for line in self.proc.stdout:
            where, _, text = line.rstrip("\n").partition("\t")
            if where == "ready":
                self.ready.set()
            elif where in self.heard:
                with self._lock:
                    self.heard[where].append(text)

    def wait_for(self, text: str, timeout: float) -> bool:
        """Until a mission state and a /diagnostics message heard contain ``text``; whether
        they did."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if all(any(text in h for h in texts) for texts in self.heard.values()):
                    return True
            time.sleep(0.02)
        return False

    def close(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._thread.join(timeout=5.0)
        self._err.close()


def damage_in_turn(damages, listener: Listener):
    """A ``kill_when``: for each damage in turn, once the store says the state it waits for and
    every damage before has been set aside (and, after the first, the respawned manager has said
    why on the mission state and /diagnostics), stop the mission manager (it cannot write the
    store again), damage the store, kill it; returns the damages done."""
    def run(proc, tmp: Path, domain: int):
        done = []
        for k, damage in enumerate(damages):
            def due(o, k=k):
                aside = list(tmp.glob("vortex-sil-*/objective.json.unreadable-*"))
                wanted = (FIRST_AT,) if k == 0 else ABORTING
                return o.get("state") in wanted and len(aside) == min(k, len(UNREADABLE))

            def act(store: Path, domain: int, damage=damage, k=k):
                if k:
                    listener.wait_for(UNREADABLE[k - 1][1], HEAR_S)
                    time.sleep(REPORT_S)
                pids = node_pids(domain, MM)
                send(pids, signal.SIGSTOP)
                damage(store)
                send(pids, signal.SIGKILL)
                return store
            store = when_store_says(due, act)(proc, tmp, domain)
            if store is None:
                break
            done.append((damage.__name__, store))
        return done
    return run


def diagnostics(bag: Path, name: str = "mission_manager") -> list[str]:
    """The messages of the node's /diagnostics statuses in the bag, in order."""
    out = []
    for m in read_ros2_messages(str(bag), topics=["/diagnostics"]):
        out += [s.message for s in m.ros_msg.status if s.name.endswith(name)]
    return out


def immutable_flag() -> bool:
    """Whether chattr +i works here (it makes a folder unwritable for root)."""
    with tempfile.TemporaryDirectory() as d:
        probe = Path(d) / "probe"
        probe.mkdir()
        ok = chattr(probe, "+i")
        chattr(probe, "-i")
    return ok


@pytest.fixture(scope="module")
def damaged(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("store")
    damages = [d for d, _why in UNREADABLE] + ([unwritable] if immutable_flag() else [])
    domain = domain_for("store::damaged")
    listener = Listener(domain)
    try:
        r = sup.Mission(sup.SCENARIOS / "mission_short.yaml", tmp, domain, "--processes",
                        *TOPICS, kill_when=damage_in_turn(damages, listener))
    finally:
        listener.close()
        for d in tmp.glob("vortex-sil-*"):
            chattr(d, "-i")
    assert [name for name, _ in r.killed] == [d.__name__ for d in damages], \
        (r.killed, r.stdout[-2000:], r.stderr[-2000:])
    return r, r.killed[0][1], len(damages), listener.heard


def test_each_unreadable_store_is_set_aside_and_the_mission_ends_safely(damaged):
    r, store, n, heard = damaged
    assert r.returncode == 5, r.stdout[-2000:] + r.stderr[-2000:]
    # respawned once per kill, each after the test's SIGKILL, and never by itself: no crash loop
    assert r.stdout.count("mission_manager (exit code -9)") == n, r.stdout
    assert r.stdout.count("mission_manager (exit code") == n, r.stdout
    assert r.left == []
    # each damage set aside, kept for a post mortem (the folder as it was)
    aside = set_aside(store.parent)
    assert len(aside) == len(UNREADABLE), aside
    assert [p.is_dir() for p in aside] == [False, False, False, True]
    # each reason, naming the file: in the mission state of the abort it started (the respawned
    # manager ends safely: hold, then surface), on /diagnostics and in the log (the topics as
    # recorded and as the test's listener heard them: REPORT_S)
    reasons = [why for _t, why in r.mission.aborting if why] + [
        mission_state_parts(x)[2] for x in heard["state"] if mission_state_parts(x)[2]]
    diags = diagnostics(r.bag) + heard["diagnostics"]
    log = (store.parent / "logs" / "mission_manager.log").read_text().splitlines()
    said = f"objective store {store} unreadable ("
    for (_damage, why), moved in zip(UNREADABLE, aside):
        def names_it(text: str) -> bool:
            return said in text and why in text and moved.name in text
        assert any(x.startswith(said) and names_it(x) for x in reasons), (why, reasons)
        assert any(names_it(m) for m in diags), (why, diags[-5:])
        assert any(names_it(line) for line in log), why
    # after the first damage the mission only held and surfaced: nothing of it resumed
    first = r.states.index("Aborting/Hold")
    assert set(r.states[first:-1]) <= {"Idle", "Aborting/Hold", "Aborting/Surface"}, r.states
    assert r.states[-2] == "Aborting/Surface"
    final = r.states[-1]
    assert final.startswith(f"MissionFailed: {said}") and UNREADABLE[-1][1] in final, final
    assert r.eta[-1][2] < 0.2                                 # at the surface (within 0.15 m)


def test_an_unwritable_store_is_resumed_from_and_the_mission_goes_on(damaged):
    r, store, n, _heard = damaged
    if n == len(UNREADABLE):
        pytest.skip("no chattr +i here (the immutable flag makes a folder unwritable for root)")
    # the last respawned manager resumed the abort it found (the store reads) and finished it,
    # unpersisted: the surfacing, then MissionFailed with the stored reason
    found = [m for m in diagnostics(r.bag) if str(store) in m and "not persisted" in m]
    assert found and "not writable" in found[-1], diagnostics(r.bag)[-5:]
    assert "resumed in Aborting/" in (store.parent / "logs" / "mission_manager.log").read_text()
    assert r.states[-1].startswith(f"MissionFailed: objective store {store} unreadable")
