"""vortex-bag report on a bag the graph recorded: every figure drawn with labelled axes, the
metrics equal to an independent computation from the same bag (read by rosbags, the path
evaluated from the segment coefficients on the wire), and a bag missing topics gives what it can
and says what it skipped."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from std_msgs.msg import String

from rosutil import domain_for
from vortex_sim import report as R
from vortex_sim.bag_metrics import read_topics
from vortex_sim.bagtool import main as bag_main
from conftest import REPO

SHORT = REPO / "test" / "scenarios" / "short.yaml"
BIN = Path(sys.executable).parent
ALL_FIGURES = ("path", "path_errors", "heading", "speed", "wrench", "thrusters",
               "depth_attitude", "timeline")


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    bag = tmp / "short.mcap"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_for("test_report")),
               ROS_LOG_DIR=str(tmp / "ros_log"), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    p = subprocess.run([str(BIN / "vortex-sil"), "--scenario", str(SHORT), "--composed",
                        "--record", str(bag)], capture_output=True, text=True, timeout=180, env=env)
    assert p.returncode == 0, p.stderr
    return bag


def copy_bag(src: Path, dst: Path, keep: set[str], extra: list[tuple[str, float, str]] = ()) -> Path:
    """A copy of ``src`` with only the topics in ``keep``, plus std_msgs/String messages
    (topic, time [s], text) on new latched channels (e.g. a mission state)."""
    with open(src, "rb") as fi, open(dst, "wb") as fo:
        reader = make_reader(fi)
        summary = reader.get_summary()
        w = Writer(fo)
        w.start(profile="ros2", library="test")
        ids, schemas = {}, {}
        for ch in summary.channels.values():
            if ch.topic not in keep:
                continue
            sc = summary.schemas[ch.schema_id]
            if sc.id not in schemas:
                schemas[sc.id] = w.register_schema(sc.name, sc.encoding, sc.data)
            ids[ch.id] = w.register_channel(ch.topic, ch.message_encoding, schemas[sc.id], ch.metadata)
        for _s, ch, m in reader.iter_messages(log_time_order=True):
            if ch.id in ids:
                w.add_message(ids[ch.id], m.log_time, m.data, m.publish_time)
        if extra:
            sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
            chans = {}
            for topic, t, text in extra:
                if topic not in chans:
                    chans[topic] = w.register_channel(topic, "cdr", sid)
                msg = String()
                msg.data = text
                w.add_message(chans[topic], int(t * 1e9), serialize_message(msg), int(t * 1e9))
        w.finish()
    return dst


def test_report_draws_every_figure_with_labelled_axes(bag, tmp_path):
    rep = R.write_report(bag, tmp_path / "rep")
    assert set(rep.figures) == set(ALL_FIGURES) and not rep.skipped
    import matplotlib.image as mpimg
    for name, p in rep.figures.items():
        img = mpimg.imread(p)
        assert img.shape[0] > 300 and img.std() > 0.05, name          # a drawn picture
    # the same figures as objects: every axes has data and both labels
    b = read_topics(bag)
    from vortex_sim.bag_metrics import read_run
    from vortex_control.vehicle import load_vehicle
    run, v = read_run(bag, b), load_vehicle()
    figs = [R.fig_path(b, run), R.fig_errors(b, run), R.fig_heading(b, run), R.fig_speed(b, run),
            R.fig_wrench(b, v), R.fig_thrusters(b, v), R.fig_depth(b, run), R.fig_timeline(b)]
    for fig in figs:
        for a in fig.axes:
            assert a.get_xlabel() and a.get_ylabel(), fig._suptitle.get_text()
            assert a.lines or a.patches, fig._suptitle.get_text()
            assert all(len(line.get_xdata()) > 0 for line in a.lines)
    md = rep.summary_file.read_text()
    assert "| cross-track error, max |" in md and all(f"({n}.png)" in md for n in ALL_FIGURES)


def independent_metrics(bag: Path) -> dict[str, float]:
    """The metrics from the bag read by rosbags, computed here without the package's cores."""
    odo, ref, forces, seg = {}, {}, [], None
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            m = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/odometry":
                st = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                q = m.pose.pose.orientation
                psi = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y ** 2 + q.z ** 2))
                tw = m.twist.twist
                odo[st] = (m.pose.pose.position.x, m.pose.pose.position.y, psi,
                           tw.linear.x, tw.linear.y, tw.angular.z)
            elif conn.topic == "/guidance/reference":
                st = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                ref[st] = dict(zip(m.name, m.position))
            elif conn.topic == "/thrusters/forces":
                forces.append(np.array(m.data))
            elif conn.topic == "/guidance/segments":
                seg = np.array(m.data), [d.size for d in m.layout.dim]
    stamps = sorted(set(odo) & set(ref))
    t = np.array(stamps) / 1e9
    X = np.array([odo[k] for k in stamps])
    Rf = {key: np.array([ref[k][key] for k in stamps]) for key in ref[stamps[0]]}
    data, (_, n_wp, n_seg) = seg
    coeffs = data[3 + 2 * n_wp:].reshape(n_seg, 8, 2)       # p(theta) = sum_j c_j theta^j
    theta = np.linspace(0.0, 1.0, 4001)
    dense = np.vstack([np.polynomial.polynomial.polyval(theta, c).T for c in coeffs])
    done = np.flatnonzero(Rf["s"] >= n_seg - 1e-9)
    follow = t <= t[done[0]]
    # path-frame errors: p - p_d in the frame of the reference tangent
    chi = np.arctan2(Rf["y_d_s"], Rf["x_d_s"])
    ex, ey = X[:, 0] - Rf["x_d"], X[:, 1] - Rf["y_d"]
    cross = -np.sin(chi) * ex + np.cos(chi) * ey
    along = np.cos(chi) * ex + np.sin(chi) * ey
    head = np.angle(np.exp(1j * (X[:, 2] - Rf["psi_d"])))
    d = np.sqrt(((X[follow, None, :2] - dense[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    speed_err = np.hypot(X[follow, 3], X[follow, 4]) - Rf["u_d"][follow]
    r, tf = X[follow, 5], t[follow]
    r_dot = np.empty_like(r)                             # central differences, one-sided ends
    r_dot[1:-1] = (r[2:] - r[:-2]) / (tf[2:] - tf[:-2])
    r_dot[0], r_dot[-1] = (r[1] - r[0]) / (tf[1] - tf[0]), (r[-1] - r[-2]) / (tf[-1] - tf[-2])
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    return {"cross_track_max_m": float(np.abs(cross[follow]).max()),
            "cross_track_rms_m": rms(cross[follow]),
            "along_track_max_m": float(np.abs(along[follow]).max()),
            "heading_error_max_deg": math.degrees(float(np.abs(head[follow]).max())),
            "distance_to_path_max_m": float(d.max()),
            "speed_error_rms_mps": rms(speed_err),
            "yaw_acceleration_rms_deg_s2": math.degrees(rms(r_dot)),
            "duration_s": float(t[done[0]]),
            "max_thruster_force_N": float(np.abs(np.array(forces)).max())}


def test_report_metrics_equal_an_independent_computation(bag, tmp_path):
    R.write_report(bag, tmp_path / "rep")
    got = json.loads((tmp_path / "rep" / "metrics.json").read_text())["metrics"]
    want = independent_metrics(bag)
    for key, value in want.items():
        # the distance to the path: a polyline of 4001 points a segment here, of 1000 there
        tol = 2e-4 if key == "distance_to_path_max_m" else 1e-9
        assert got[key] == pytest.approx(value, rel=1e-9, abs=tol), key
    assert got["cross_track_max_m"] > 0.0 and got["duration_s"] > 5.0


def test_bag_missing_topics_gives_what_it_can(bag, tmp_path, capsys):
    small = copy_bag(bag, tmp_path / "small.mcap", {"/odometry", "/clock"},
                     extra=[("/supervisor/mission_state", 0.0, "SEARCH_GATE"),
                            ("/supervisor/mission_state", 4.0, "PASS_GATE")])
    assert bag_main(["report", str(small), "--out", str(tmp_path / "small")]) == 0
    out = capsys.readouterr().out
    got = sorted(p.stem for p in (tmp_path / "small").glob("*.png"))
    assert got == ["depth_attitude", "path", "timeline"]
    doc = json.loads((tmp_path / "small" / "metrics.json").read_text())
    assert doc["metrics"] == {} and "/guidance/reference" in doc["skipped"]["metrics"]
    for name in ("path_errors", "heading", "speed", "wrench", "thrusters"):
        assert name in doc["skipped"] and f"skipped {name}: no " in out
    md = (tmp_path / "small" / "summary.md").read_text()
    assert "Skipped:" in md and "wrench: no /control/wrench in the bag" in md
    # the mission state has its own row in the timeline
    b = read_topics(small)
    assert [v for _, v in b.mission] == ["SEARCH_GATE", "PASS_GATE"]
    assert [a.get_ylabel() for a in R.fig_timeline(b).axes] == ["mission state"]


@pytest.mark.parametrize("argv, message", [
    (["report", "/nonexistent.mcap", "--out", "x"], "cannot read"),
    (["report", str(REPO / "README.md"), "--out", "x"], "not a readable MCAP file"),
])
def test_report_bad_input_one_line_exit_2(argv, message, capsys, tmp_path):
    argv = [a if a != "x" else str(tmp_path / "x") for a in argv]
    assert bag_main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vortex-bag: error:") and message in err[0]


def test_a_foreign_forces_message_is_left_out_and_the_readers_survive(bag, tmp_path):
    """Issue 21, item 3: a /thrusters/forces message of 3 values from another node (a test
    publisher) in a recorded run. The readers leave it out and count it, as the simulator
    refused it (before: numpy could not stack it with the 8-value ones, and vortex-sil's
    summary, vortex-bag plot and report ended with an error)."""
    from std_msgs.msg import Float64MultiArray
    dst = tmp_path / "foreign.mcap"
    with open(bag, "rb") as fi, open(dst, "wb") as fo:
        reader = make_reader(fi)
        summary = reader.get_summary()
        w = Writer(fo)
        w.start(profile="ros2", library="test")
        ids, schemas = {}, {}
        for ch in summary.channels.values():
            sc = summary.schemas[ch.schema_id]
            if sc.id not in schemas:
                schemas[sc.id] = w.register_schema(sc.name, sc.encoding, sc.data)
            ids[ch.id] = w.register_channel(ch.topic, ch.message_encoding, schemas[sc.id],
                                            ch.metadata)
        forces = next(i for c, i in ids.items() if summary.channels[c].topic == "/thrusters/forces")
        injected = False
        for _s, ch, m in reader.iter_messages(log_time_order=True):
            w.add_message(ids[ch.id], m.log_time, m.data, m.publish_time)
            if ch.topic == "/thrusters/forces" and not injected and m.log_time > 2 * 10**9:
                foreign = Float64MultiArray(data=[1.0, 2.0, 3.0])
                w.add_message(forces, m.log_time, serialize_message(foreign), m.log_time)
                injected = True
        w.finish()
    assert injected
    b = read_topics(dst)
    assert b.counts["rejected"] == read_topics(bag).counts.get("rejected", 0) + 1
    assert all(len(f) == 8 for f in b.forces)
    assert bag_main(["plot", str(dst), str(tmp_path / "foreign.png")]) == 0
    assert bag_main(["report", str(dst), "--out", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "foreign.png").stat().st_size > 0
