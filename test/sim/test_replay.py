"""vortex-replay as a process into a subscriber: the recorded bytes, in order, with the recorded
timing scaled by --rate, /clock recorded or synthesised, --topics and --start; bad input is one
line and exit code 2."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions

from rosutil import domain_for, processes_in_domain
from vortex_msgs_py import contract as C
from vortex_msgs_py.bag import BagWriter
from vortex_msgs_py.contract import reader_qos
from vortex_sim import replay

BIN = Path(sys.executable).parent
NS = 1_000_000_000
T0 = 100 * NS                  # log time of the first message (sim time)
SPAN_NS = NS                   # the bag lasts 1 s
TOPICS = (C.CLOCK, C.ODOMETRY, C.WRENCH, C.CONTROL_MODE)


# ----------------------------------------------------------------------------- harness
@pytest.fixture
def ros_env(request, tmp_path, monkeypatch):
    """Environment of this test's ROS processes: loopback, a domain of its own in 150..229;
    afterwards no process may be left in that domain."""
    domain = domain_for(request.node.nodeid, range(150, 230))
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": str(domain),
           "ROS_LOG_DIR": str(tmp_path / "ros_log")}
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    yield dict(os.environ, **env)
    assert processes_in_domain(domain) == [], "a process of this test is still running"


@pytest.fixture
def sink(ros_env):
    """A raw subscriber to every topic of the bag: ``received[topic]`` = [(bytes, t_wall)]."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]),
               signal_handler_options=SignalHandlerOptions.NO)
    s = Sink(context)
    yield s
    s.close()
    context.try_shutdown()


class Sink:
    def __init__(self, context) -> None:
        self.node = Node("sink", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[tuple[bytes, float]]] = {}
        for t in TOPICS:
            self.node.create_subscription(t.msg_type, t.name, self._cb(t.name), reader_qos(t),
                                          raw=True)

    def _cb(self, name):
        def cb(data: bytes) -> None:
            self.received.setdefault(name, []).append((bytes(data), time.monotonic()))
        return cb

    def replay(self, env, tmp_path, *args, interrupt_after: int | None = None):
        """Run vortex-replay with ``args`` while spinning (SIGINT to it once ``interrupt_after``
        odometry messages arrived); (exit code, stdout, stderr)."""
        self.received = {}
        err = tmp_path / "replay.err"
        p = subprocess.Popen([*_script("vortex-replay", "vortex_sim.replay"), *args],
                             env=env, start_new_session=True, stdout=subprocess.PIPE,
                             stderr=open(err, "w"), text=True)
        start = time.monotonic()
        try:
            while p.poll() is None:
                self.executor.spin_once(timeout_sec=0.01)
                if (interrupt_after is not None
                        and len(self.received.get(C.ODOMETRY.name, [])) >= interrupt_after):
                    os.killpg(p.pid, signal.SIGINT)
                    interrupt_after = None
                assert time.monotonic() - start < 60, "vortex-replay did not end"
            end = time.monotonic() + 0.3
            while time.monotonic() < end:
                self.executor.spin_once(timeout_sec=0.01)
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
                subprocess.run([str(BIN / "fastdds"), "shm", "clean"], capture_output=True)
        return p.returncode, p.stdout.read(), err.read_text()

    def payloads(self, name: str) -> list[bytes]:
        return [d for d, _ in self.received.get(name, [])]

    def span(self, name: str) -> float:
        times = [t for _, t in self.received[name]]
        return times[-1] - times[0]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def _script(name: str, module: str) -> list[str]:
    exe = BIN / name
    return [str(exe)] if exe.exists() else [sys.executable, "-m", module]


@pytest.fixture
def bag(tmp_path):
    """1 s of sim time: /clock and /odometry at 20 Hz, /control/wrench at 10 Hz, two control
    modes; returns (path, [(topic, log_time_ns, bytes)] in log-time order)."""
    rows = []
    for k in range(21):
        t = T0 + k * NS // 20
        clock = C.CLOCK.msg_type()
        clock.clock.sec, clock.clock.nanosec = divmod(t, NS)
        rows.append((C.CLOCK.name, t, serialize_message(clock)))
        odo = C.ODOMETRY.msg_type()
        odo.header.stamp = clock.clock
        odo.pose.pose.position.x = float(k)
        rows.append((C.ODOMETRY.name, t, serialize_message(odo)))
        if k % 2 == 0:
            w = C.WRENCH.msg_type()
            w.wrench.force.x = float(k)
            rows.append((C.WRENCH.name, t, serialize_message(w)))
        if k in (0, 14):
            rows.append((C.CONTROL_MODE.name, t, serialize_message(
                C.CONTROL_MODE.msg_type(data="MANEUVER" if k == 0 else "DP"))))
    path = tmp_path / "small.mcap"
    with BagWriter(path, [(t.name, t.type_name, t.qos) for t in TOPICS]) as writer:
        for topic, t, data in rows:
            writer.write(topic, data, t)
    return path, rows


def _of(rows, name, start_ns=0):
    return [d for topic, t, d in rows if topic == name and t >= start_ns]


def _unpadded(received: list[bytes], sent: list[bytes]) -> list[bytes]:
    """``received`` with DDS's padding of the serialized payload to a multiple of 4 bytes
    removed where it is exactly that (zeros after the ``sent`` bytes)."""
    out = []
    for r, s in zip(received, sent):
        pad = -len(s) % 4
        out.append(s if r == s + bytes(pad) else r)
    return out + received[len(sent):]


# ----------------------------------------------------------------------------- tests
def test_replay_republishes_the_recorded_bytes_and_rate_scales_the_timing(ros_env, sink, bag,
                                                                         tmp_path):
    path, rows = bag
    spans = {}
    for rate in (1.0, 2.0):
        code, out, err = sink.replay(ros_env, tmp_path, str(path), "--rate", str(rate),
                                     "--wait", "10")
        assert code == 0, err
        for t in TOPICS:
            sent = _of(rows, t.name)
            assert _unpadded(sink.payloads(t.name), sent) == sent, (rate, t.name)
        spans[rate] = sink.span(C.ODOMETRY.name)
        assert f"replayed {len(rows)} messages" in out
        assert f"{C.ODOMETRY.name} 21" in out
    assert 0.35 < spans[2.0] / spans[1.0] < 0.75, spans
    assert 0.5 * SPAN_NS / NS < spans[1.0] < 3.0 * SPAN_NS / NS, spans


def test_topics_filter_start_skips_and_clock_is_synthesised(ros_env, sink, bag, tmp_path):
    path, rows = bag
    code, out, err = sink.replay(ros_env, tmp_path, str(path), "--topics", C.ODOMETRY.name,
                                 "--start", "0.5", "--wait", "10")
    assert code == 0, err
    start = T0 + NS // 2
    sent = _of(rows, C.ODOMETRY.name, start)
    assert _unpadded(sink.payloads(C.ODOMETRY.name), sent) == sent
    assert sink.payloads(C.WRENCH.name) == sink.payloads(C.CONTROL_MODE.name) == []
    clocks = [deserialize_message(d, C.CLOCK.msg_type).clock for d in sink.payloads(C.CLOCK.name)]
    assert [c.sec * NS + c.nanosec for c in clocks] == [t for topic, t, _ in rows
                                                        if topic == C.ODOMETRY.name and t >= start]


def test_sigint_stops_the_replay(ros_env, sink, bag, tmp_path):
    path, _ = bag
    code, out, err = sink.replay(ros_env, tmp_path, str(path), "--rate", "0.2", "--wait", "10",
                                 interrupt_after=2)
    assert code == 130, err
    assert "interrupted after" in out
    assert 2 <= len(sink.payloads(C.ODOMETRY.name)) < 21


@pytest.mark.parametrize("case, why", [
    ("missing", "no such file"),
    ("text", "not an MCAP file"),
    ("empty", "empty file"),
    ("truncated", "not finalised"),
    ("topic", "--topics: /nope not in the bag"),
    ("rate0", "--rate must be a positive number"),
    ("rate-", "--rate must be a positive number"),
    ("start", "beyond the end of the bag"),
    ("start-", "--start must be a non-negative"),
    ("option", "unrecognized arguments"),
    ("none", "required"),
])
def test_bad_input_is_one_line_and_exit_2(bag, tmp_path, capsys, case, why):
    path, _ = bag
    text = tmp_path / "text.mcap"
    text.write_text("hello\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-100])
    p = str(path)
    argv = {"missing": [str(tmp_path / "nope.mcap")], "text": [str(text)], "empty": [str(empty)],
            "truncated": [str(cut)], "topic": [p, "--topics", "/odometry", "/nope"],
            "rate0": [p, "--rate", "0"], "rate-": [p, "--rate=-1"], "start": [p, "--start", "1.5"],
            "start-": [p, "--start=-1"], "option": [p, "--bogus"], "none": []}[case]
    assert replay.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("vortex-replay: error: ") and why in err, err


def test_console_script_refuses_in_one_line(ros_env, tmp_path):
    r = subprocess.run([*_script("vortex-replay", "vortex_sim.replay"),
                        str(tmp_path / "nope.mcap")], env=ros_env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr == f"vortex-replay: error: {tmp_path / 'nope.mcap'}: no such file\n"
