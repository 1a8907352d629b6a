"""System tests of vortex-sil: the whole graph on a short scenario, as processes and composed,
recorded, and the bag read back (by rosbags, an independent reader, and by our metrics).

The lockstep SIL computes what the in-process loop computes, so the three ways of running agree
to rounding; the run is deterministic; every node exits, nothing is left in /dev/shm; a node
that dies or a Ctrl-C stops the run with a finalised bag."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from rosutil import ShmWatch, domain_for, processes_in_domain, released
from vortex_common.control_modes import ControlMode
from vortex_control.vehicle import load_vehicle
from vortex_msgs_py import contract as C
from vortex_msgs_py import convert as V
from vortex_sim.bag_metrics import bag_metrics, read_run
from vortex_sim.closed_loop import run_closed_loop
from vortex_sim.scenario import load_scenario
from conftest import REPO

SHORT = REPO / "test" / "scenarios" / "short.yaml"
BIN = Path(sys.executable).parent


def sil_env(domain: int, tmp: Path) -> dict[str, str]:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(tmp / "ros_log"),
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")


def sil(args, domain, tmp, timeout=180):
    return subprocess.run([str(BIN / "vortex-sil"), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=sil_env(domain, tmp))


class Run:
    def __init__(self, mode: str, tmp: Path, domain: int, namespace: str = "/") -> None:
        self.bag = tmp / f"{mode}.mcap"
        self.namespace = namespace
        shm = ShmWatch(domain)
        args = ["--scenario", SHORT, "--record", self.bag] + (["--composed"] if mode == "composed" else [])
        if namespace != "/":
            args += ["--namespace", namespace]
        self.proc = sil(args, domain, tmp)
        self.domain = domain
        self.shm_left = shm.leaked()


@pytest.fixture(scope="module")
def inprocess():
    return run_closed_loop(load_scenario(SHORT))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The module's runs of the short scenario, each made once when a test first needs it:
    ``runs("processes")`` at the root, ``runs("composed")`` under the namespace /manta."""
    made: dict[str, Run] = {}

    def get(mode: str) -> Run:
        if mode not in made:
            made[mode] = Run(mode, tmp_path_factory.mktemp(mode), domain_for(f"test_sil::{mode}"),
                             namespace="/manta" if mode == "composed" else "/")
        return made[mode]
    return get


@pytest.fixture(scope="module", params=["processes", "composed"])
def run(request, runs):
    """The short scenario as processes at the root, and composed under the namespace /manta
    (the same assertions hold: the same trajectory as the in-process loop)."""
    return runs(request.param)


def test_run_exits_cleanly_and_loses_nothing(run):
    assert run.proc.returncode == 0, run.proc.stderr
    assert "0 lost" in run.proc.stdout, run.proc.stdout
    assert processes_in_domain(run.domain) == []
    assert not run.shm_left, f"Fast DDS files left in /dev/shm: {run.shm_left}"
    assert run.bag.is_file()


def test_bag_has_every_contract_topic_with_its_type_and_decodes(run):
    with AnyReader([run.bag]) as reader:          # rosbags: definitions from the bag only
        types = {c.topic: c.msgtype for c in reader.connections}
        for t in C.RECORDED_TOPICS:
            name = t.resolve(run.namespace)      # /manta/odometry under /manta; /clock stays
            if t.publisher == "perception":      # no world, no perception emulator
                assert name not in types
                continue
            assert types.get(name) == t.type_name, (name, types.get(name))
        if run.namespace != "/":
            assert not set(types) & {t.name for t in C.TOPICS if not t.is_global}, types
        n = 0
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            n += 1
    assert n > 1000


def test_one_answer_per_step(run):
    r = read_run(run.bag)
    counts = r.counts
    steps = len(r.t)                      # distinct stamps answered by guidance
    assert steps > 1000
    # The first step is resent if the chain did not answer it in 0.5 s (discovery), so a
    # stream may have a copy or two of it, never more.
    for t in (C.ODOMETRY, C.REFERENCE, C.WRENCH, C.CONTROL_STATE, C.FORCES):
        assert steps <= counts[t.name] <= steps + 3, (t.name, counts[t.name], steps)
    # /clock every 0.1 s of sim time (clock_period_s), i.e. every 5th step; the display pose
    # too (reference_pose_period_s), the first reference of each 0.1 s, stamped on the period
    assert abs(counts[C.CLOCK.name] - steps / 5) <= 3, counts[C.CLOCK.name]
    assert abs(counts[C.REFERENCE_POSE.name] - steps / 5) <= 3, counts[C.REFERENCE_POSE.name]
    assert counts[C.WAYPOINTS.name] == counts[C.SEGMENTS.name] == counts[C.PATH.name] == 1


def test_three_ways_of_running_agree(run, inprocess):
    """Lockstep over topics computes what the in-process loop computes: the same trajectory
    step for step, so the same path-following metrics. (The runs end differently: in-process
    settle_s after s reached the end, the simulator settle_s after the vehicle arrived.)"""
    r = read_run(run.bag)
    n = min(len(r.t), len(inprocess.t))
    assert n > 0.9 * len(inprocess.t)
    np.testing.assert_allclose(r.t[:n], inprocess.t[:n], rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.eta[:n], inprocess.eta[:n], rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.nu[:n], inprocess.nu[:n], rtol=0, atol=1e-9)
    m, ref = bag_metrics(r), inprocess.metrics
    for key in ("cross_track_max_m", "cross_track_rms_m", "along_track_max_m",
                "heading_error_max_deg", "heading_error_rms_deg", "distance_to_path_max_m",
                "duration_s"):
        np.testing.assert_allclose(m[key], ref[key], rtol=1e-6, atol=1e-9, err_msg=key)
    assert m["cross_track_max_m"] < 0.25


def test_forces_within_limits_and_modes(run):
    r = read_run(run.bag)
    th = load_vehicle().thrusters
    assert r.forces.shape[1] == 8
    assert np.all(r.forces <= th.f_max + 1e-9) and np.all(r.forces >= th.f_min - 1e-9)
    assert [m for _, m in r.modes] == [ControlMode.MANEUVER, ControlMode.DP]
    assert r.t_finish is not None and r.t[-1] > r.t_finish    # the run went on in DP


def test_runs_are_deterministic(runs):
    """Two runs of the same scenario record the same odometry and commands, bit for bit: the
    module's two runs, every node its own process at the root and every node in one process
    under a namespace (/manta/odometry in the bag), the same trajectory."""
    a, b = runs("processes"), runs("composed")
    assert a.proc.returncode == 0 and b.proc.returncode == 0, (a.proc.stderr, b.proc.stderr)
    with AnyReader([b.bag]) as reader:
        names = {c.topic for c in reader.connections}
    assert {"/manta/odometry", "/manta/thrusters/forces", "/clock"} <= names, names
    assert "/odometry" not in names
    ra, rb = read_run(a.bag), read_run(b.bag)
    np.testing.assert_array_equal(ra.t, rb.t)
    np.testing.assert_array_equal(ra.eta, rb.eta)
    np.testing.assert_array_equal(ra.nu, rb.nu)
    np.testing.assert_array_equal(without_resent_first_step(ra.forces),
                                  without_resent_first_step(rb.forces))


def without_resent_first_step(f):
    """The commands with the copies of the first step's answer dropped (see vortex_sim.simulator_node:
    the first odometry is resent until the chain answers it)."""
    k = 1
    while k < len(f) and np.array_equal(f[k], f[0]):
        k += 1
    return np.vstack([f[:1], f[k:]])


def wait_for_stepping(domain, bag, timeout=90.0):
    """Wait until the run records (its bag, under the run's own name until it is over, holds
    a few chunks): the graph is up and stepping, however loaded the machine is."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        part = list(bag.parent.glob(f"{bag.stem}.*.part.mcap"))
        if part and part[0].stat().st_size > 150_000:
            return
        time.sleep(0.1)
    raise AssertionError(f"the run never recorded: {processes_in_domain(domain)}")


def run_and_disturb(domain, tmp_path, bag, disturb):
    """Start vortex-sil on path A, call ``disturb(process)`` once it is stepping, and return
    (exit code, stderr) when it has stopped."""
    p = subprocess.Popen([str(BIN / "vortex-sil"), "--scenario", "path_a", "--record", str(bag)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=sil_env(domain, tmp_path))
    try:
        wait_for_stepping(domain, bag)
        disturb(p)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    return p.returncode, err


def test_a_dying_node_stops_the_run_and_is_named(request, tmp_path):
    domain = domain_for(request.node.nodeid)
    shm = ShmWatch(domain)
    bag = tmp_path / "die.mcap"

    def kill_controller(_p):
        victim = [pid for pid, c in processes_in_domain(domain) if "vortex-controller" in c]
        assert victim
        os.kill(victim[0], signal.SIGKILL)
    code, err = run_and_disturb(domain, tmp_path, bag, kill_controller)
    assert code == 1, err
    assert "controller" in err and "exited with code -9" in err
    assert processes_in_domain(domain) == []
    assert not shm.leaked()
    with AnyReader([bag]) as reader:              # the bag was finalised anyway
        assert sum(1 for _ in reader.messages()) > 0


def test_ctrl_c_stops_everything_and_finalises_the_bag(request, tmp_path):
    domain = domain_for(request.node.nodeid)
    bag = tmp_path / "int.mcap"
    code, err = run_and_disturb(domain, tmp_path, bag, lambda p: p.send_signal(signal.SIGINT))
    assert code == 130, err
    assert processes_in_domain(domain) == []
    with AnyReader([bag]) as reader:
        topics = {c.topic for c in reader.connections}
        assert C.ODOMETRY.name in topics
        assert sum(1 for _ in reader.messages()) > 100


def test_real_time_paces_sim_time_and_measures_latency(request, tmp_path):
    t0 = time.monotonic()
    r = sil(["--scenario", SHORT, "--real-time", "--duration", "2"], domain_for(request.node.nodeid),
            tmp_path)
    wall = time.monotonic() - t0
    assert r.returncode == 0, r.stderr
    assert "latency: median" in r.stdout
    assert wall >= 2.0                     # 2 s of sim time took at least 2 s


@pytest.mark.parametrize("args, words", [
    (["--scenario", "no_such_scenario"], "no such file"),
    (["--duration", "-1"], "--duration"),
    (["--record", "x.bag"], ".mcap"),
    (["--topics", "/odometry"], "only with --record"),
    (["--record", "x.mcap", "--topics", "/nope"], "unknown topic"),
    (["--processes", "--composed"], "not allowed"),
    (["--namespace", "/9lives"], "not a ROS namespace"),
    (["--namespace", "/a//b"], "not a ROS namespace"),
])
def test_bad_arguments_are_one_line_errors(request, tmp_path, args, words):
    r = sil(args, domain_for(request.node.nodeid), tmp_path, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], r.stderr


@pytest.mark.parametrize("old, new, words", [
    ("[4.0, 1.0]", "[0.0, 0.0]", "waypoints[1]"),                     # the scenario's own check
    ("u_max: 0.5", "u_max: 5.0", "guidance.u_max: 5.0 is above the maximum 3"),  # a node's range
    ("settle_s: 2.0", "settle_s: 2.0\nthruster_faults: [{index: 9, at_s: 1.0, kind: dead}]",
     "thruster_faults[0].index: thruster 9 is out of range 0..7"),   # against the vehicle
])
def test_bad_scenario_file_is_refused_naming_the_field(request, tmp_path, old, new, words):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SHORT.read_text().replace(old, new))
    before = {p.name for p in Path(tempfile.gettempdir()).glob("vortex-sil-*")}
    r = sil(["--scenario", bad], domain_for(request.node.nodeid), tmp_path, timeout=60)
    assert r.returncode == 2
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert processes_in_domain(domain_for(request.node.nodeid)) == []
    assert {p.name for p in Path(tempfile.gettempdir()).glob("vortex-sil-*")} <= before


def test_replayed_odometry_drives_the_guidance_offline(request, tmp_path, run, ros):
    """vortex-replay of a SIL bag's /clock, /odometry and segments into a guidance node of this
    test, in MANEUVER: it computes, stamp for stamp, the references the bag recorded while the
    path was followed. (The control mode is not replayed: a guidance that falls behind the
    replayed odometry on a loaded machine took the recorded switch to DP before the odometry
    of that time, and answered earlier steps in DP; the ordering across topics is the
    recorder's, not the reader's.)"""
    from rclpy.parameter import Parameter

    from vortex_guidance.guidance_node import GuidanceNode
    from vortex_msgs_py import cdr as R
    if run.proc.returncode:
        pytest.skip("the SIL run failed (reported by another test)")
    recorded = read_run(run.bag)
    # exact pairing: every replayed odometry is answered (the robot's newest keeps only the
    # newest of a burst, and the path variable would be integrated over other steps); the
    # widest freshness window (60 s, twice the replayed 30 s): this process may fall seconds
    # of sim time behind the replayed /clock on a loaded machine
    ros.add(GuidanceNode(context=ros.context,
                         parameter_overrides=[Parameter("use_sim_time", value=True),
                                              Parameter("pairing", value="exact"),
                                              Parameter("odometry_timeout_s", value=60.0),
                                              *released()]))
    got = {}

    def keep(msg):
        t, v = R.reference_from_cdr(msg)
        got[t] = v
    sink = ros.add(__import__("rclpy").create_node("sink", context=ros.context))
    sink.create_subscription(C.REFERENCE.msg_type, C.REFERENCE.name, keep, C.reader_qos(C.REFERENCE),
                             raw=True)
    mode = sink.create_publisher(C.CONTROL_MODE.msg_type, C.CONTROL_MODE.name, C.CONTROL_MODE.qos)
    mode.publish(V.mode_msg(ControlMode.MANEUVER))                  # latched
    env = sil_env(ros.domain, tmp_path)
    p = subprocess.Popen([str(BIN / "vortex-replay"), str(run.bag), "--topics", C.CLOCK.name,
                          C.ODOMETRY.name, C.SEGMENTS.name, "--rate", "8"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        ros.spin_until(lambda: p.poll() is not None, 60.0)
        ros.spin_for(0.5)
    finally:
        if p.poll() is None:
            p.kill()
    out, err = p.communicate()
    assert p.returncode == 0, err
    # the path-following part of the run: up to the reference that reached the last waypoint
    # (then the waypoint source switched to DP)
    s_path = recorded.ref[:, V.reference_index("s")]
    end = int(np.argmax(s_path >= len(recorded.waypoints) - 1 - 1e-9)) + 1
    assert 0.8 * len(s_path) < end < len(s_path)
    stamps = (recorded.t[:end] * 1e9).round().astype(np.int64)
    common = [k for k, t in enumerate(stamps) if int(t) in got]
    assert len(common) > 0.95 * len(stamps), (len(common), len(stamps))
    for k in common:
        np.testing.assert_allclose(got[int(stamps[k])], recorded.ref[k], rtol=0, atol=1e-12)


def test_figure_from_the_bag(runs, tmp_path):
    """vortex-bag plot draws the summary figure of a recorded run (the composed one, under
    /manta); bad input is one line."""
    run = runs("composed")
    if run.proc.returncode:
        pytest.skip("the SIL run failed (reported by another test)")
    png = tmp_path / "run.png"
    r = subprocess.run([str(BIN / "vortex-bag"), "plot", str(run.bag), str(png)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert png.stat().st_size > 50_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    m = bag_metrics(read_run(run.bag))
    assert f"cross-track max {m['cross_track_max_m']:.3f} m" in r.stdout
    only_clock = tmp_path / "clock.mcap"
    from vortex_msgs_py.bag import BagWriter
    from vortex_msgs_py.convert import clock_msg
    from rclpy.serialization import serialize_message
    with BagWriter(only_clock, [(C.CLOCK.name, C.CLOCK.type_name, C.CLOCK.qos)]) as w:
        w.write(C.CLOCK.name, serialize_message(clock_msg(5)), 5)
    for args, words in ((["plot", str(run.bag), str(tmp_path / "x.jpg")], ".png"),
                        (["plot", str(tmp_path / "none.mcap"), str(png)], "cannot read"),
                        (["plot", str(only_clock), str(png)], "no /odometry")):
        bad = subprocess.run([str(BIN / "vortex-bag"), *args], capture_output=True, text=True,
                             timeout=60)
        assert bad.returncode == 2 and words in bad.stderr, bad.stderr
        assert len(bad.stderr.strip().splitlines()) == 1
