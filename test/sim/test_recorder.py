"""vortex-recorder as a process: what a test node publishes is in the bag (rosbags decodes it),
SIGINT and SIGTERM finalise the file, a SIGKILLed bag is recovered by vortex-bag; parameters
are checked."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from rosutil import domain_for, processes_in_domain
from vortex_msgs_py import contract as C
from vortex_msgs_py.bag import BagError, recover, topic_counts
from vortex_msgs_py.parameters import ParameterError
from vortex_sim.recorder_node import RecorderNode
from vortex_sim.sil import shm_held_by

BIN = Path(sys.executable).parent
NS = 1_000_000_000
#: Recorded in these tests: streams and one latched state topic.
STREAMS = (C.CLOCK, C.ODOMETRY, C.WRENCH, C.FORCES)
STATE = C.CONTROL_MODE
PROBE = -1.0      # value marking the probe messages sent until the recorder is seen to receive


# ----------------------------------------------------------------------------- harness
@pytest.fixture
def ros_env(request, tmp_path, monkeypatch):
    """Environment of this test's ROS processes: loopback, a domain of its own in 150..229;
    afterwards no process may be left in that domain."""
    domain = domain_for(request.node.nodeid, range(150, 230))
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": str(domain),
           "ROS_LOG_DIR": str(tmp_path / "ros_log"), "VORTEX_STATS_DIR": str(tmp_path)}
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    yield dict(os.environ, **env)
    assert processes_in_domain(domain) == [], "a process of this test is still running"


@pytest.fixture
def ctx(ros_env):
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]),
               signal_handler_options=SignalHandlerOptions.NO)
    yield context
    context.try_shutdown()


@pytest.fixture
def procs(ros_env):
    """Processes started by a test; any still running at the end are SIGKILLed (and their
    shared-memory files removed)."""
    started: list[subprocess.Popen] = []
    yield started
    killed = False
    for p in started:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
            killed = True
    if killed:
        clean_shm()


def clean_shm() -> None:
    subprocess.run([str(BIN / "fastdds"), "shm", "clean"], capture_output=True, timeout=30)


def _script(name: str, module: str) -> list[str]:
    exe = BIN / name
    return [str(exe)] if exe.exists() else [sys.executable, "-m", module]


def start_recorder(procs, env, tmp_path, output: Path, *params: str) -> subprocess.Popen:
    """The recorder as vortex-sil starts it (vortex_sim.attach: it writes its stats file)."""
    args = [sys.executable, "-m", "vortex_sim.attach", "vortex-recorder", "--ros-args",
            "-p", f"output:={output}"]
    for p in params:
        args += ["-p", p]
    p = subprocess.Popen(args, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                         stderr=open(tmp_path / "recorder.err", "w"))
    procs.append(p)
    return p


class Source:
    """A test node with a contract publisher for each of ``topics``."""

    def __init__(self, context, topics):
        self.node = Node("source", context=context)
        self.pubs = {t.name: self.node.create_publisher(t.msg_type, t.name, t.qos)
                     for t in topics}

    def wait_matched(self, timeout_s: float = 10.0) -> None:
        end = time.monotonic() + timeout_s
        while any(p.get_subscription_count() == 0 for p in self.pubs.values()):
            assert time.monotonic() < end, "the recorder's subscriptions never matched"
            time.sleep(0.01)

    def publish(self, name: str, value: float) -> None:
        t = C.topic(name)
        msg = t.msg_type()
        if t is C.CLOCK:
            msg.clock.sec, msg.clock.nanosec = (0, 1) if value == PROBE else (int(value), 0)
        elif t is C.ODOMETRY:
            msg.pose.pose.position.x = value
        elif t is C.WRENCH:
            msg.wrench.force.x = value
        elif t is C.FORCES:
            msg.data = [value] * 8
        elif t is C.CONTROL_MODE:
            msg.data = "probe" if value == PROBE else f"mode{int(value)}"
        self.pubs[name].publish(msg)

    def wait_acked(self) -> None:
        for p in self.pubs.values():
            p.wait_for_all_acked(Duration(seconds=5))

    def close(self) -> None:
        self.node.destroy_node()


def value_of(topic: str, msg) -> float:
    """What :meth:`Source.publish` put into a decoded message."""
    if topic == C.CLOCK.name:
        return PROBE if (msg.clock.sec, msg.clock.nanosec) == (0, 1) else float(msg.clock.sec)
    if topic == C.ODOMETRY.name:
        return msg.pose.pose.position.x
    if topic == C.WRENCH.name:
        return msg.wrench.force.x
    if topic == C.FORCES.name:
        assert list(msg.data) == [msg.data[0]] * 8
        return float(msg.data[0])
    return PROBE if msg.data == "probe" else float(msg.data[len("mode"):])


def wait_until_recording(src: Source, output: Path, tmp_path: Path, timeout_s: float = 15.0):
    """Send probes on every topic until the file being written (recovered on the side) holds
    one of each: only then is each subscription matched on the recorder's side too (a writer
    can see the match before the reader does, and what it sends meanwhile is lost)."""
    end = time.monotonic() + timeout_s
    snap = tmp_path / "probe.mcap"
    while True:
        for name in src.pubs:
            src.publish(name, PROBE)
        time.sleep(0.1)
        if output.exists():
            try:
                counts = recover(output, snap)
            except BagError:
                counts = {}
            if counts and all(counts.get(n, 0) > 0 for n in src.pubs):
                return
        assert time.monotonic() < end, f"the recorder did not record every topic: {counts}"


def publish_run(src: Source, n: int, n_state: int) -> None:
    """``n`` messages 0..n-1 on each stream (clock i at i s), ``n_state`` latched changes spaced
    out (the writer keeps only the last one)."""
    every = n // n_state if n_state else n + 1
    for i in range(n):
        for t in STREAMS:
            src.publish(t.name, float(i))
        if n_state and i % every == 0 and i // every < n_state:
            src.publish(STATE.name, float(i // every))
            time.sleep(0.1)
    src.wait_acked()


def read_bag(path: Path) -> dict[str, list[tuple[int, float]]]:
    """(log time, value) per topic, probes left out, decoded by rosbags from the bag's own
    definitions."""
    out: dict[str, list[tuple[int, float]]] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as r:
        for c, t, raw in r.messages():
            v = value_of(c.topic, r.deserialize(raw, c.msgtype))
            if v != PROBE:
                out.setdefault(c.topic, []).append((t, v))
    return out


# ----------------------------------------------------------------------------- tests
@pytest.mark.parametrize("sig, sim_time", [(signal.SIGINT, False), (signal.SIGTERM, True)])
def test_recorder_keeps_every_message_and_finalises_on_signal(ros_env, ctx, procs, tmp_path,
                                                              sig, sim_time):
    n, n_state = 300, 4
    out = tmp_path / "bag" / "run.mcap"          # the folder is created by the recorder
    topics = [t.name for t in (*STREAMS, STATE)]
    rec = start_recorder(procs, ros_env, tmp_path, out, f"topics:=[{','.join(topics)}]",
                         "flush_period_s:=0.05", f"use_sim_time:={str(sim_time).lower()}")
    src = Source(ctx, (*STREAMS, STATE))
    try:
        src.wait_matched()
        wait_until_recording(src, out, tmp_path)
        publish_run(src, n, n_state)
    finally:
        src.close()
    os.killpg(rec.pid, sig)
    assert rec.wait(timeout=15) == 0, (tmp_path / "recorder.err").read_text()

    got = read_bag(out)                          # a normal reader: the file is finalised
    for t in STREAMS:
        assert [v for _, v in got[t.name]] == [float(i) for i in range(n)], t.name
    assert [v for _, v in got[STATE.name]] == [float(i) for i in range(n_state)]
    stats = json.loads((tmp_path / "recorder.json").read_text())
    assert stats["recorded"] == topic_counts(out) == stats["received"]
    if sim_time:
        # /clock is logged at the time it carries, everything else at a clock value received
        assert [t for t, _ in got[C.CLOCK.name]] == [i * NS for i in range(n)]
        clock_values = {0, 1} | {i * NS for i in range(n)}
        for t in (C.ODOMETRY, C.WRENCH, C.FORCES, STATE):
            assert {ts for ts, _ in got[t.name]} <= clock_values, t.name
    else:
        wall = time.time_ns()
        for t in (*STREAMS, STATE):
            assert all(wall - 60 * NS < ts <= wall for ts, _ in got[t.name])


def test_sigkilled_bag_is_recovered_by_vortex_bag(ros_env, ctx, procs, tmp_path):
    n = 400
    out = tmp_path / "killed.mcap"
    rec = start_recorder(procs, ros_env, tmp_path, out,
                         f"topics:=[{','.join(t.name for t in STREAMS)}]", "flush_period_s:=0.05")
    src = Source(ctx, STREAMS)
    try:
        src.wait_matched()
        wait_until_recording(src, out, tmp_path)
        publish_run(src, n, 0)
        time.sleep(0.2)
        for t in STREAMS:                       # closes the chunk of the run (period passed)
            src.publish(t.name, PROBE)
        time.sleep(0.3)
    finally:
        src.close()
    # its own segments (the port files, fastrtps_port<N> and their sem.fastrtps_port<N>_mutex,
    # are shared with every participant on the machine)
    held = {n for n in shm_held_by(rec.pid) if "fastrtps" in n and "fastrtps_port" not in n}
    assert held
    os.killpg(rec.pid, signal.SIGKILL)
    rec.wait(timeout=10)
    clean_shm()
    assert not {n for n in held if (Path("/dev/shm") / n).exists()}, "/dev/shm files left"
    fixed = tmp_path / "fixed.mcap"
    r = subprocess.run([*_script("vortex-bag", "vortex_sim.bagtool"), "recover", str(out),
                        str(fixed)], env=ros_env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    got = read_bag(fixed)
    for t in STREAMS:
        values = [v for _, v in got.get(t.name, [])]
        assert 0 < len(values) <= n, t.name
        assert values == [float(i) for i in range(len(values))], t.name   # complete chunks


def test_recorder_parameters_are_checked(ctx, tmp_path):
    def make(**params):
        return RecorderNode(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                              for k, v in params.items()])
    with pytest.raises(ParameterError, match="output: required"):
        make()
    with pytest.raises(ParameterError, match=r"must end in \.mcap"):
        make(output=str(tmp_path / "x.bag"))
    with pytest.raises(ParameterError, match="unknown topic.*/nope.*the contract has: /clock"):
        make(output=str(tmp_path / "x.mcap"), topics=["/odometry", "/nope"])
    with pytest.raises(ParameterError, match="chunk_size_kib"):
        make(output=str(tmp_path / "x.mcap"), chunk_size_kib=0)
    node = make(output=str(tmp_path / "x.mcap"), topics="/odometry, /clock")
    try:
        assert [t.name for t in node.topics] == ["/odometry", "/clock"]
        assert node.stats()["recorded"] == {"/odometry": 0, "/clock": 0}
        node.close()
        node.on_message("/odometry", True, b"\x00\x01\x00\x00")  # late: counted, not written
        assert node.stats()["rejected"] == {"message after the bag was closed": 1}
    finally:
        node.destroy_node()
    assert topic_counts(tmp_path / "x.mcap") == {"/odometry": 0, "/clock": 0}
    node = make(output=str(tmp_path / "all.mcap"))
    try:
        assert [t.name for t in node.topics] == [t.name for t in C.RECORDED_TOPICS]
    finally:
        node.destroy_node()


def test_recorder_refusal_is_one_line_and_exit_2(ros_env, procs, tmp_path):
    p = subprocess.run([*_script("vortex-recorder", "vortex_sim.recorder"), "--ros-args", "-p",
                        "topics:=[/odometry,/nope]", "-p", f"output:={tmp_path / 'x.mcap'}"],
                       env=ros_env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and p.stderr.startswith(
        "vortex-recorder: error: -p topics:=[/odometry,/nope]: topics:")    # names the rule
    assert not (tmp_path / "x.mcap").exists()

