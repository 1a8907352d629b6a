"""The graph's processes under faults (issue 9): bad values and stamps injected on the topics of
a running graph, a stopped node, a long waypoint list, a killed or hung-up launcher, a taken
domain, two runs at once under load, hostile files. Each node must survive, thrust must be zero
while it has to be and back within a control period after, and nothing may be lost or left
behind. What the nodes do with each kind of bad input is in docs/faults.md.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rosbags.highlevel import AnyReader

from rosutil import ShmWatch, domain_for, processes_in_domain
from vortex_msgs_py import contract as C
from vortex_msgs_py import convert as V
from vortex_msgs_py.bag import read_raw
from vortex_msgs_py.cdr import forces_from_cdr, reference_from_cdr
from vortex_msgs_py.convert import MessageError
from conftest import REPO

SHORT = REPO / "test" / "scenarios" / "short.yaml"
BIN = Path(sys.executable).parent
NS = 1_000_000_000
STEP_NS = 20_000_000
ODOMETRY_REPEATS = 3


def sil_env(domain: int | None, tmp: Path, **extra: str) -> dict[str, str]:
    env = dict(os.environ, ROS_LOG_DIR=str(tmp / "ros_log"),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", **extra)
    if domain is None:
        env.pop("ROS_DOMAIN_ID", None)
    else:
        env["ROS_DOMAIN_ID"] = str(domain)
    return env


def start_sil(args, env, **kw) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "vortex-sil"), *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, **kw)


def pids(domain: int, script: str) -> list[int]:
    """The processes of node console script ``script`` in ``domain``: started by it, or as
    vortex-sil starts a node (``python -m vortex_sim.attach <script>``)."""
    return [p for p, c in processes_in_domain(domain) if f"bin/{script} " in c + " "
            or f"vortex_sim.attach {script} " in c + " " or c.split(" ")[0].endswith(script)]


def wait_for_recording(domain: int, bag: Path, timeout: float = 90.0) -> None:
    """Until the run's bag (recorded under a name of its own) holds a few chunks: the graph is
    up and stepping, whatever the load on the machine."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        part = list(bag.parent.glob(f"{bag.stem}.*.part.mcap"))
        if part and part[0].stat().st_size > 150_000:
            return
        time.sleep(0.1)
    raise AssertionError(f"the run did not record: {processes_in_domain(domain)}")


def wait_until_locked(domain: int, pid: int, timeout: float = 60.0) -> bool:
    """Until process ``pid`` holds vortex-sil's lock of ``domain`` (it writes its PID into the
    lock file once it has the lock)."""
    from vortex_sim.sil import _lock_path
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if _lock_path(domain).read_text().split() == [str(pid)]:
                return True
        except OSError:
            pass
        time.sleep(0.05)
    return False


def run_dir_of(err: str) -> Path:
    return Path(re.search(r"run directory \(params, logs, stats\): (\S+)", err).group(1))


def stats_of(run_dir: Path) -> dict[str, dict]:
    return {f.stem: json.loads(f.read_text()) for f in (run_dir / "stats").glob("*.json")}


class Injector:
    """A node in the run's domain, on its sim time, that publishes on the contract topics."""

    def __init__(self, domain: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("injector", context=self.context,
                                      parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.pub = {t.name: self.node.create_publisher(t.msg_type, t.name, t.qos)
                    for t in (C.ODOMETRY, C.WRENCH, C.FORCES, C.WAYPOINTS)}
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def spin_until(self, cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end and not cond():
            self.executor.spin_once(timeout_sec=0.02)
        return cond()

    def wait_for_sim_time(self, t_ns: int, timeout: float = 60.0) -> None:
        assert self.spin_until(lambda: self.now_ns() >= t_ns, timeout), "no /clock"

    def send(self, topic: C.Topic, msg) -> None:
        self.pub[topic.name].publish(msg)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


def allocator_forces(bag: Path) -> list[tuple[float, np.ndarray]]:
    """(log time [s], the 8 forces) of every /thrusters/forces message of ``bag`` but the one
    of 3 values the faulted run injects as another node's."""
    out = []
    for _, _, t, d in read_raw(bag, [C.FORCES.name]):
        try:
            out.append((t / NS, forces_from_cdr(d, 8)))
        except MessageError:
            continue
    return out


def sim_time_at(stats: dict, mono_ns: int) -> float:
    """The sim time [s] the simulator had published by CLOCK_MONOTONIC ``mono_ns``."""
    pairs = np.array(stats["simulator"]["odometry_times"])
    k = np.searchsorted(pairs[:, 1], mono_ns, side="right") - 1
    return pairs[max(k, 0), 0] / NS


# ----------------------------------------------------------------------------- the robot's path
@pytest.fixture(scope="module")
def faulted_run(tmp_path_factory):
    """One real-time run of path A, every node its own process with the robot's pairing, and in
    it, one after the other: absurd values on odometry, wrench and forces, an odometry from
    1000 s in the future, the controller stopped for 2 s, and a 1000-waypoint list."""
    tmp = tmp_path_factory.mktemp("faults")
    domain = domain_for("test_faults::faulted_run")
    bag = tmp / "faults.mcap"
    shm = ShmWatch(domain)
    p = start_sil(["--scenario", "path_a", "--real-time", "--duration", "14", "--record", bag,
                   "--keep-run-dir"], sil_env(domain, tmp))
    inj = Injector(domain)
    marks = {}
    try:
        inj.wait_for_sim_time(2 * NS)
        # (a tenth of a second apart: the robot's queues keep the newest message only. Each
        # bad odometry goes out ODOMETRY_REPEATS times: a reader late by one of the simulator's
        # 20 ms periods, on a loaded machine, finds the simulator's next odometry in its queue
        # instead of the injected one)
        for _ in range(ODOMETRY_REPEATS):
            now = inj.now_ns() + 1                  # not a stamp of the simulator's own
            inj.send(C.ODOMETRY, V.odometry_msg(now, (1e300, 0.0, 1.0, 0.0, 0.0, 0.0),
                                                (0.0,) * 6))
            inj.spin_until(lambda: False, 0.1)
        for _ in range(ODOMETRY_REPEATS):
            now = inj.now_ns() + 1
            inj.send(C.ODOMETRY, V.odometry_msg(now + 1000 * NS, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
                                                (0.0,) * 6))
            inj.spin_until(lambda: False, 0.1)
        inj.send(C.WRENCH, V.wrench_msg(inj.now_ns() + 1, [1e200, 0.0, 0.0, 0.0, 0.0, 0.0]))
        inj.spin_until(lambda: False, 0.1)
        inj.send(C.FORCES, V.forces_msg([1e308] * 8))
        inj.spin_until(lambda: False, 0.1)
        inj.send(C.FORCES, V.forces_msg([1.0, 2.0, 3.0]))      # another node's, 3 values
        marks["absurd_ns"] = now
        inj.wait_for_sim_time(4 * NS)
        ctl = pids(domain, "vortex-controller")
        assert len(ctl) == 1, processes_in_domain(domain)
        marks["stop_mono"] = time.perf_counter_ns()
        os.kill(ctl[0], signal.SIGSTOP)
        time.sleep(2.0)
        marks["cont_mono"] = time.perf_counter_ns()
        os.kill(ctl[0], signal.SIGCONT)
        inj.wait_for_sim_time(8 * NS)
        rng = np.random.default_rng(0)
        start = np.array([3.0, 0.5])
        wp = start + np.cumsum(np.abs(rng.normal(0.5, 0.15, (1000, 2))), axis=0)
        inj.send(C.WAYPOINTS, V.path_msg(0, np.vstack([start, wp]), 1.0))
        marks["waypoints_ns"] = inj.now_ns()
        out, err = p.communicate(timeout=120)
    finally:
        inj.close()
        if p.poll() is None:
            p.kill()
    return {"proc": p, "out": out, "err": err, "bag": bag, "domain": domain, "marks": marks,
            "stats": stats_of(run_dir_of(err)), "shm_left": shm.leaked()}


def test_every_node_survives_the_faults_and_nothing_is_lost_or_left(faulted_run):
    r = faulted_run
    assert r["proc"].returncode == 0, r["err"]
    assert " 0 lost" in r["out"], r["out"]
    assert processes_in_domain(r["domain"]) == []
    assert not r["shm_left"], r["shm_left"]
    st = r["stats"]
    # the pose 1e300 m away and the odometry from the future: refused by each of its readers
    # (guidance, the controller, the allocator's failure detector), at least twice of the
    # 2 x ODOMETRY_REPEATS sent (the others may have been replaced in a reader's queue of one
    # by the simulator's next odometry before the reader took them)
    assert st["guidance"]["rejected"].get("odometry", 0) >= 2, st["guidance"]["rejected"]
    assert st["controller"]["rejected"].get("odometry", 0) >= 2, st["controller"]["rejected"]
    allocator_rejected = st["thrust_allocator"]["rejected"]
    assert allocator_rejected.get("odometry", 0) >= 2, allocator_rejected
    # the wrench of 1e200 N and the forces of 1e308 N: saturated (the physics), not refused;
    # the 3 forces of another node: refused by the simulator (when its newest-sample queue
    # held them), left out of the summary's reading of the bag (issue 21, item 3: vortex-sil
    # exited with 2 and a numpy error, no summary, the bag left as .part.mcap). A wrench refused
    # for its stamp alone is the freshness check at work, not a refused value: the controller's
    # clock (sim time) stands still while it is stopped, so after SIGCONT it may answer an
    # odometry the allocator, its clock already on, finds older than its 0.3 s.
    stamp_only = st["thrust_allocator"]["rejected_stamp"]
    by_value = {k for k, n in allocator_rejected.items() if n > stamp_only.get(k, 0)}
    assert by_value == {"odometry"}, (allocator_rejected, stamp_only)
    assert set(st["simulator"]["rejected"]) <= {"thruster forces"}
    assert "cross-track error" in r["out"] and r["bag"].is_file(), r["out"]
    from vortex_sim.bag_metrics import read_topics
    b = read_topics(r["bag"])
    assert b.counts[C.FORCES.name] == len(b.forces) + 1 and all(len(f) == 8 for f in b.forces)
    with AnyReader([r["bag"]]) as reader:                 # the bag is whole and decodes
        n = sum(1 for _ in reader.messages())
    assert n > 3000


def test_a_stopped_controller_means_zero_thrust_and_fresh_answers_when_it_resumes(faulted_run):
    """2 s of SIGSTOP (item 3): the watchdog holds zero thrust; after SIGCONT the controller
    answers the newest odometry at once, no queued old one (before: 2.3-3 s more of zero
    thrust while a backlog went by)."""
    r = faulted_run
    st, m = r["stats"], r["marks"]
    period = STEP_NS / NS
    t_stop, t_cont = sim_time_at(st, m["stop_mono"]), sim_time_at(st, m["cont_mono"])
    forces = allocator_forces(r["bag"])
    timeout = 0.3 + 0.1                                    # watchdog_timeout_s + its check
    held = [f for t, f in forces if t_stop + timeout + period < t < t_cont - period]
    assert held and not any(np.any(f) for f in held), "thrust while the controller was stopped"
    # every wrench answered after the resume is for an odometry sent after it (give or take a
    # step): nothing stale from the queue
    sent = dict(map(tuple, st["simulator"]["odometry_times"]))
    after = [(stamp, mono) for stamp, mono in st["thrust_allocator"]["command_times"]
             if mono > m["cont_mono"]]
    assert after
    stale = [stamp for stamp, _ in after if stamp in sent and sent[stamp] < m["cont_mono"] - STEP_NS]
    assert not stale, f"{len(stale)} answers to odometry from before the resume"
    first_stamp, first_mono = after[0]
    recovery_ms = (first_mono - m["cont_mono"]) / 1e6
    print(f"thrust back {recovery_ms:.1f} ms after SIGCONT (control period {period * 1e3:.0f} ms), "
          f"answering odometry t = {first_stamp / NS:.2f} s")
    # zero thrust may last until the first answer after the resume (its wrench may still be on
    # its way when a loaded machine wakes the controller late), not beyond: no backlog
    resumed = max(t_cont + 5 * period, first_stamp / NS)
    zero_after = [t for t, f in forces if t > resumed + 1e-9 and not np.any(f)]
    assert not zero_after or zero_after[0] > t_cont + 1.0, zero_after[:3]
    assert recovery_ms < 500.0


def test_a_long_waypoint_list_does_not_stop_the_references(faulted_run):
    """1000 waypoints published mid-run (item 5): before, no reference for 2.6-3.8 s and zero
    thrust for 2.8-4.1 s on this machine."""
    r = faulted_run
    t_wp = r["marks"]["waypoints_ns"] / NS
    stamps = np.array(sorted(reference_from_cdr(d)[0] for _, _, _, d in
                             read_raw(r["bag"], [C.REFERENCE.name]))) / NS
    later = stamps[stamps >= t_wp - 0.5]
    gap = float(np.diff(later).max())
    print(f"largest gap between references around the 1000-waypoint list: {gap * 1e3:.0f} ms")
    assert gap < 0.5, gap
    forces = allocator_forces(r["bag"])
    assert all(np.any(f) for t, f in forces if t > t_wp + 0.1), "zero thrust after the new list"
    assert r["stats"]["path_generator"]["published"][C.SEGMENTS.name] == 2


# ----------------------------------------------------------------------------- the lockstep SIL
def test_a_stalled_lockstep_names_the_node_that_did_not_answer(request, tmp_path):
    """A stopped controller stalls the lockstep (item 10): vortex-sil names the controller,
    not the simulator. (Its stall timeout shortened through a config directory of the test's
    own.)"""
    cfg = tmp_path / "config"
    shutil.copytree(REPO / "config", cfg)
    nodes = cfg / "nodes.yaml"
    nodes.write_text(nodes.read_text().replace("stall_timeout_s: 10.0", "stall_timeout_s: 2.0"))
    domain = domain_for(request.node.nodeid)
    bag = tmp_path / "stall.mcap"
    p = start_sil(["--scenario", "path_a", "--record", bag],
                  sil_env(domain, tmp_path, VORTEX_CONFIG_DIR=str(cfg)))
    try:
        wait_for_recording(domain, bag)
        victim = pids(domain, "vortex-controller")
        assert victim
        os.kill(victim[0], signal.SIGSTOP)
        _, err = p.communicate(timeout=90)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 1, err
    line = next(ln for ln in err.splitlines() if "error:" in ln)
    assert "lockstep stalled" in line and "the controller did not answer" in line, line
    assert "stopped" in line
    assert processes_in_domain(domain) == []


def test_the_kill_switch_in_a_lockstep_run_zeroes_thrust_and_the_run_goes_on(request,
                                                                            tmp_path):
    """The operator's kill switch during a lockstep SIL run (the short path, processes): the
    controller answers every step with a zero wrench while it is on (it used to answer nothing,
    and the lockstep stalled), the thrusters are at zero, and after the release the vehicle
    finishes its path."""
    from std_msgs.msg import Bool
    domain = domain_for(request.node.nodeid)
    bag = tmp_path / "kill.mcap"
    p = start_sil(["--scenario", SHORT, "--duration", "60", "--record", bag, "--keep-run-dir"],
                  sil_env(domain, tmp_path))
    inj = Injector(domain)
    kill = inj.node.create_publisher(Bool, C.KILL_SWITCH.name, C.KILL_SWITCH.qos)
    try:
        inj.wait_for_sim_time(5 * NS, timeout=90)       # under way (it settles for 2 s)
        kill.publish(Bool(data=True))
        inj.wait_for_sim_time(15 * NS)
        kill.publish(Bool(data=False))
        out, err = p.communicate(timeout=120)
    finally:
        inj.close()
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    assert " 0 lost" in out and "path finished after" in out, out
    st = stats_of(run_dir_of(err))
    forces = [(t / NS, forces_from_cdr(d, 8)) for _, _, t, d in read_raw(bag, [C.FORCES.name])]
    zero = [t for t, f in forces if not np.any(f)]
    # a stretch of zero thrust of about the 10 s between the two messages (as the nodes heard
    # them: the recorder's log of the switch gives the sim times)
    switched = [t / NS for _, _, t, _ in read_raw(bag, [C.KILL_SWITCH.name])]
    assert len(switched) >= 2, switched
    on, off = switched[-2], switched[-1]
    assert 4.0 < on < off and 8.0 < off - on < 14.0, switched
    inside = [f for t, f in forces if on + 0.1 < t < off - 0.1]
    assert inside and not any(np.any(f) for f in inside), "thrust while killed"
    assert any(np.any(f) for t, f in forces if t > off + 0.5), "no thrust after the release"
    assert len(zero) >= 0.9 * (off - on) / (STEP_NS / NS)
    # every step answered (the simulator's count), the controller's zeros included
    assert st["controller"]["published"][C.WRENCH.name] >= st["simulator"]["published"][C.ODOMETRY.name] - 2


def test_the_nodes_die_with_a_killed_launcher_and_the_bag_is_finalised(request, tmp_path):
    """kill -9 of vortex-sil (item 7): the nodes get SIGTERM from the kernel (parent-death
    signal) and stop; the recorder finalises the bag, left under the run's own name."""
    domain = domain_for(request.node.nodeid)
    shm = ShmWatch(domain)
    bag = tmp_path / "k.mcap"
    p = start_sil(["--scenario", "path_a", "--record", bag], sil_env(domain, tmp_path))
    try:
        wait_for_recording(domain, bag)
        assert len(processes_in_domain(domain)) >= 7
        p.kill()
        p.wait()
        t0 = time.monotonic()
        while processes_in_domain(domain) and time.monotonic() - t0 < 20:
            time.sleep(0.1)
        gone = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
    assert processes_in_domain(domain) == [], processes_in_domain(domain)
    print(f"every node gone {gone:.2f} s after kill -9 of vortex-sil")
    left = list(tmp_path.glob("k.*.part.mcap"))
    assert len(left) == 1 and not bag.exists()
    with AnyReader(left) as reader:                      # finalised: an ordinary reader takes it
        assert sum(1 for _ in reader.messages()) > 100
    assert not shm.leaked()


def test_sighup_stops_the_run_like_ctrl_c(request, tmp_path):
    """A closed terminal (item 7): SIGHUP stops every node and finalises the bag, exit 130."""
    domain = domain_for(request.node.nodeid)
    bag = tmp_path / "h.mcap"
    p = start_sil(["--scenario", "path_a", "--record", bag], sil_env(domain, tmp_path))
    try:
        wait_for_recording(domain, bag)
        p.send_signal(signal.SIGHUP)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    assert processes_in_domain(domain) == [] and " 0 lost" in out, out
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) > 100


def test_two_runs_at_once_under_load_both_succeed_and_a_taken_domain_is_refused(request,
                                                                                  tmp_path):
    """Two runs at once recording to the same file, one composed (item 9: under the load of
    the other it lost messages and printed wrong metrics) and one with every node its own
    process (item 8: scripts/demo twice); both lose nothing and agree with the in-process loop.
    A third run on the domain one of them holds is refused (item 8)."""
    from vortex_sim.bag_metrics import bag_metrics, read_run
    from vortex_sim.closed_loop import run_closed_loop
    from vortex_sim.scenario import load_scenario
    bag = tmp_path / "same.mcap"
    runs = [start_sil(["--scenario", SHORT, "--record", bag, "--json", tmp_path / f"{i}.json"]
                      + (["--composed"] if i == 0 else []), sil_env(None, tmp_path))
            for i in range(2)]
    taken = domain_for(request.node.nodeid)
    # (in real time, so that it still holds the domain when the third run, started on a loaded
    # machine, looks: a lockstep holder could finish first, and the third run then succeeded;
    # composed: it only has to hold the domain)
    holder = start_sil(["--scenario", SHORT, "--real-time", "--duration", "20", "--composed"],
                       sil_env(taken, tmp_path))
    assert wait_until_locked(taken, holder.pid), "the holder never took its domain"
    refused = subprocess.run([str(BIN / "vortex-sil"), "--scenario", SHORT], capture_output=True,
                             text=True, timeout=60, env=sil_env(taken, tmp_path))
    holder.send_signal(signal.SIGINT)            # (it has done its part)
    outs = [r.communicate(timeout=180) for r in runs]
    holder.communicate(timeout=180)
    assert refused.returncode == 2
    assert refused.stderr.strip().count("\n") == 0
    assert f"ROS_DOMAIN_ID={taken} is in use by another vortex-sil run" in refused.stderr
    ref = run_closed_loop(load_scenario(SHORT)).metrics
    for r, (out, err) in zip(runs, outs):
        assert r.returncode == 0, err
        assert " 0 lost" in out, out
    for i in range(2):
        m = json.loads((tmp_path / f"{i}.json").read_text())
        np.testing.assert_allclose(m["cross_track_max_m"], ref["cross_track_max_m"], rtol=1e-6)
    assert bag.is_file() and not list(tmp_path.glob("same.*.part.mcap"))
    np.testing.assert_allclose(bag_metrics(read_run(bag))["cross_track_max_m"],
                               ref["cross_track_max_m"], rtol=1e-6)


def test_ten_thousand_waypoints_run_and_a_reversal_is_refused_at_start(request, tmp_path):
    """Item 5: a 10,000-waypoint scenario runs in lockstep (before: "lockstep stalled" after
    32 s); a 180 degree reversal is refused before anything starts, naming the waypoint
    (before: a stall after 15 s)."""
    import yaml
    rng = np.random.default_rng(1)
    wp = np.vstack([[0.0, 0.0], np.cumsum(np.abs(rng.normal(1.0, 0.3, (10_000, 2))), axis=0)])
    big = tmp_path / "big.yaml"
    big.write_text(yaml.safe_dump({"name": "big", "waypoints": wp.round(3).tolist(),
                                   "depth_m": 1.0, "duration_s": 2.0}))
    domain = domain_for(request.node.nodeid)
    t0 = time.monotonic()
    r = subprocess.run([str(BIN / "vortex-sil"), "--scenario", big], capture_output=True,
                       text=True, timeout=180, env=sil_env(domain, tmp_path))
    print(f"10,000 waypoints: the run and its summary took {time.monotonic() - t0:.1f} s")
    assert r.returncode == 0, r.stderr
    assert "100 steps" in r.stdout and " 0 lost" in r.stdout, r.stdout
    rev = tmp_path / "reversal.yaml"
    rev.write_text(SHORT.read_text().replace("- [8.0, 0.0]", "- [8.0, 0.0]\n  - [4.0, 1.0]"))
    r = subprocess.run([str(BIN / "vortex-sil"), "--scenario", rev], capture_output=True,
                       text=True, timeout=60, env=sil_env(domain, tmp_path))
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "waypoints[3]" in r.stderr and "vanishes" in r.stderr, r.stderr


@pytest.mark.parametrize("content, words", [
    (None, "aliases"),                                   # a billion laughs
    ("".join(" " * i + f"k{i}:\n" for i in range(3000)), "nested deeper"),
    (bytes(range(256)) * 8, "not a UTF-8 text file"),
])
def test_a_hostile_scenario_file_is_one_line_exit_2(request, tmp_path, content, words):
    """Item 12: before, a hang, a 3,000-line traceback, an error without the file's name."""
    from test_config import billion_laughs
    f = tmp_path / "scenario.yaml"
    content = billion_laughs() if content is None else content
    (f.write_bytes if isinstance(content, bytes) else f.write_text)(content)
    t0 = time.monotonic()
    r = subprocess.run([str(BIN / "vortex-sil"), "--scenario", f], capture_output=True,
                       text=True, timeout=60, env=sil_env(domain_for(request.node.nodeid), tmp_path))
    print(f"{words}: refused in {time.monotonic() - t0:.2f} s (process start included)")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert str(f) in r.stderr and words in r.stderr


def test_a_dead_owners_shm_files_go_even_while_another_process_maps_them():
    """Issue 21, item 5: a participant that wrote to a killed one's port keeps it mapped (an
    outside node attached to a SIGKILLed simulator), so the rule "no live process maps it" kept
    4 files for ever. A Fast DDS file whose lock (``<name>_el``) no live owner holds is the
    dead one's: removed with its lock and semaphore, mapped or not; one whose lock is held, or
    that is younger than SHM_SETTLE_S (a participant setting up), is kept."""
    import fcntl
    import mmap
    from vortex_sim.sil import SHM_SETTLE_S, remove_unused_shm
    shm = Path("/dev/shm")
    tag = f"fastrtps_vortextest{os.getpid()}"
    sets = {k: [f"{tag}{k}", f"{tag}{k}_el", f"sem.{tag}{k}_mutex"]
            for k in ("dead", "live", "young")}
    old = time.time() - 10 * SHM_SETTLE_S
    for k, names in sets.items():
        for n in names:
            (shm / n).write_bytes(b"\0" * 4096)
            if k != "young":
                os.utime(shm / n, (old, old))
    mapped = open(shm / sets["dead"][0], "r+b")          # mapped by a live process: this one
    view = mmap.mmap(mapped.fileno(), 4096)
    owner = open(shm / sets["live"][1], "rb")             # a live owner holds its lock
    fcntl.flock(owner, fcntl.LOCK_EX)
    try:
        removed = set(remove_unused_shm())
        assert set(sets["dead"]) <= removed, removed
        assert not removed & (set(sets["live"]) | set(sets["young"])), removed
        assert all((shm / n).exists() for n in sets["live"] + sets["young"])
    finally:
        view.close()
        mapped.close()
        owner.close()
        for names in sets.values():
            for n in names:
                (shm / n).unlink(missing_ok=True)


def test_the_leak_check_counts_only_what_its_own_runs_processes_held():
    """The harness's leak check (rosutil.ShmWatch): two processes, one in the watched domain
    and one in another (a test on the other xdist worker), each open a Fast DDS-like file in
    /dev/shm and are SIGKILLed; only the watched domain's file is its leak, and a file nobody
    held for the run (one this process made) is not either."""
    shm = Path("/dev/shm")
    tag = f"fastrtps_vortexwatch{os.getpid()}"
    mine, theirs, other = shm / f"{tag}_mine_el", shm / f"{tag}_theirs_el", shm / f"{tag}_x"
    hold = ("import sys, time\nf = open(sys.argv[1], 'wb')\nprint('open', flush=True)\n"
            "time.sleep(60)\n")
    domain = domain_for(f"{__name__}::watch")
    procs = []
    watch = ShmWatch(domain, period=0.05)
    try:
        for path, d in ((mine, domain), (theirs, domain + 1)):
            procs.append(subprocess.Popen([sys.executable, "-c", hold, str(path)],
                                          stdout=subprocess.PIPE, text=True,
                                          env=dict(os.environ, ROS_DOMAIN_ID=str(d))))
            assert procs[-1].stdout.readline() == "open\n"
        other.write_bytes(b"")
        looked = watch.samples                           # sampled twice with both open
        end = time.monotonic() + 30.0
        while watch.samples < looked + 2 and time.monotonic() < end:
            time.sleep(0.01)
        for p in procs:
            p.kill()
            p.wait()
        assert watch.leaked(wait=0.5) == {mine.name}
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        for path in (mine, theirs, other):
            path.unlink(missing_ok=True)


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid``."""
    out = []
    for d in Path("/proc").iterdir():
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        if d.name.isdigit() and ppid == pid:
            out.append(int(d.name))
    return out


@pytest.mark.parametrize("when", ["starting", "2.6 s"])
def test_an_early_stop_is_a_clean_stop(request, tmp_path, when):
    """Issue 21, item 6: SIGINT while the nodes are still importing and starting (as soon as
    their processes exist, and 2.6 s after the start) left a KeyboardInterrupt traceback in
    every node's log and no bag. Now: exit 130, no traceback anywhere, and a bag of what there
    was or one line saying there is none; no process or /dev/shm file left."""
    domain = domain_for(request.node.nodeid)
    bag = tmp_path / "e.mcap"
    shm = ShmWatch(domain, period=0.05)
    t0 = time.monotonic()
    p = start_sil(["--scenario", "path_a", "--record", bag, "--keep-run-dir"],
                  sil_env(domain, tmp_path))
    try:
        if when == "starting":
            end = time.monotonic() + 60
            while time.monotonic() < end and not _children(p.pid):
                time.sleep(0.02)                      # the first node process is there
        else:
            time.sleep(max(0.0, 2.6 - (time.monotonic() - t0)))
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=90)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, err
    logs = run_dir_of(err) / "logs"
    for log in logs.glob("*.log"):
        assert "Traceback" not in log.read_text(), (log.name, log.read_text()[-3000:])
    assert "Traceback" not in err, err
    errors = [ln for ln in err.splitlines() if ": error: " in ln]
    if bag.exists():
        with AnyReader([bag]) as reader:                 # finalised: an ordinary reader takes it
            sum(1 for _ in reader.messages())
        assert errors == ["vortex-sil: error: interrupted"], err
    else:
        assert errors == ["vortex-sil: error: interrupted before the recorder had begun: "
                          "no bag"], err
        assert not list(tmp_path.glob("e.*.part.mcap"))
    assert processes_in_domain(domain) == [], processes_in_domain(domain)
    assert not shm.leaked()
    shutil.rmtree(run_dir_of(err), ignore_errors=True)
