"""vortex-sil with a world: the survey of the RoboSub course recorded and read back (every
perception topic at every camera frame, what the core computes from the recorded odometry,
obstacles reported exactly when they are in the front zone, the closest approach in the
summary), the same seed recording the same noisy perception, and bad world files refused
before anything starts."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader

from rosutil import ShmWatch, domain_for, processes_in_domain
from test_perception import oracle_front
from vortex_msgs_py import contract as C
from vortex_msgs_py.convert import bearing_from_msg, pose_array_from_msg
from vortex_sim.bag_metrics import read_track
from vortex_sim.perception import Perception
from vortex_sim.scenario import load_scenario
from vortex_sim.shapes import load_hull
from vortex_sim.world import CLASSES, hull_clearances
from conftest import REPO

BIN = Path(sys.executable).parent
NOISY = REPO / "test" / "scenarios" / "robosub_noisy.yaml"
PERCEPTION_TOPICS = [t for t in C.TOPICS if t.publisher == "perception"]
CAMERA_NS = 100_000_000


def sil(args, domain, tmp, timeout=240):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(tmp / "ros_log"),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.run([str(BIN / "vortex-sil"), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=env)


def read_topics(bag: Path) -> dict[str, list]:
    """Decoded messages per topic, in bag order (rclpy's deserialiser)."""
    out = defaultdict(list)
    types = {t.name: t.msg_type for t in C.TOPICS}
    with open(bag, "rb") as fh:
        for _s, ch, msg in make_reader(fh).iter_messages(log_time_order=False):
            if ch.topic in types and ch.topic != C.ODOMETRY.name:
                out[ch.topic].append(deserialize_message(msg.data, types[ch.topic]))
    return out


class Survey:
    def __init__(self, tmp: Path) -> None:
        self.bag, self.json = tmp / "survey.mcap", tmp / "survey.json"
        self.domain = domain_for("test_sil_world::survey")
        shm = ShmWatch(self.domain)
        # (composed: the perception node as a process of its own is the noisy pair's)
        self.proc = sil(["--scenario", "robosub_survey", "--record", self.bag, "--json", self.json,
                         "--keep-run-dir", "--composed"], self.domain, tmp)
        run_dir = Path(self.proc.stderr.strip().rsplit(": ", 1)[-1])
        self.stats = {f.stem: json.loads(f.read_text()) for f in (run_dir / "stats").glob("*.json")}
        log = run_dir / "logs" / "perception.log"
        self.perception_log = log.read_text()[-2000:] if log.is_file() else ""
        self.shm_left = shm.leaked()
        self.scenario = load_scenario("robosub_survey")


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    s = Survey(tmp_path_factory.mktemp("survey"))
    if s.proc.returncode != 0:
        pytest.fail(f"vortex-sil failed: {s.proc.stderr}")
    s.topics = read_topics(s.bag)
    s.t, s.eta = read_track(s.bag)
    s.pose = {int(round(t * 1e9)): e for t, e in zip(s.t, s.eta)}
    return s


def test_the_run_records_every_perception_topic_and_leaves_nothing(survey):
    assert "0 lost" in survey.proc.stdout, survey.proc.stdout
    assert processes_in_domain(survey.domain) == []
    assert not survey.shm_left
    with AnyReader([survey.bag]) as reader:        # rosbags, definitions from the bag only
        types = {c.topic: c.msgtype for c in reader.connections}
        for t in C.RECORDED_TOPICS:
            assert types.get(t.name) == t.type_name, t.name
        conns = [c for c in reader.connections if c.topic in {t.name for t in PERCEPTION_TOPICS}]
        n = sum(1 for conn, _t, raw in reader.messages(connections=conns)
                if reader.deserialize(raw, conn.msgtype) is not None)
    assert n > 5000
    assert len(survey.topics[C.WORLD_MARKERS.name]) == 1


def test_a_frame_at_every_camera_period_stamped_like_its_odometry(survey):
    frames = [t for t in survey.pose if t % CAMERA_NS == 0]
    assert len(frames) > 1000
    for t in PERCEPTION_TOPICS:
        if t in (C.WORLD_MARKERS, C.PINGER_FREQUENCY):
            continue
        got = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in survey.topics[t.name]]
        assert got == frames, (t.name, survey.stats.get("perception"), survey.perception_log)


def test_perception_reports_what_the_core_sees_from_the_recorded_pose(survey):
    per = Perception(survey.scenario.world)
    by_topic = {c: survey.topics[C.PERCEPTION_CLASSES[c].name] for c in CLASSES}
    seen = defaultdict(int)
    for k, m in enumerate(survey.topics[C.PERCEPTION_GATE.name]):
        t_ns = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        obs = per.observe(t_ns, survey.pose[t_ns])
        for c in CLASSES:
            _, poses = pose_array_from_msg(by_topic[c][k])
            np.testing.assert_allclose(poses, obs.objects[c], atol=1e-9, err_msg=c)
            seen[c] += len(poses) > 0
        _, b, _hz = bearing_from_msg(survey.topics[C.PINGER.name][k])
        np.testing.assert_allclose(b, obs.pinger_bearing(survey.scenario.world.pingers[0].frequency_hz),
                                   atol=1e-9)
    # the survey passes the gate, a path marker, the buoys and the octagon
    for c in ("gate", "path_marker", "buoy", "octagon"):
        assert seen[c] > 10, (c, dict(seen))


def test_every_reported_obstacle_is_in_the_front_zone_and_one_in_it_is_reported(survey):
    reported = survey.topics[C.PERCEPTION_OBSTACLES.name]
    truth = survey.topics[C.WORLD_OBSTACLES.name]
    inside_frames = []
    n_reported = 0
    for m, g in zip(reported, truth):
        t_ns, poses = pose_array_from_msg(m)
        t2, true = pose_array_from_msg(g)
        assert t_ns == t2
        eta = survey.pose[t_ns]
        for p in poses:
            assert oracle_front(eta, p[:3]), (t_ns, p)     # inside the zone of the pose then
            n_reported += 1
        inside = [q for q in true if oracle_front(eta, q[:3])]
        if inside:
            inside_frames.append(t_ns)
            for q in inside:                               # and every one inside is reported
                assert np.min(np.linalg.norm(poses[:, :3] - q[:3], axis=1)) < 1e-9, t_ns
    # the diver crosses in front: inside the zone for more than a second in one stretch
    runs, start = [], None
    for a, b in zip([None] + inside_frames, inside_frames):
        if a is None or b - a > CAMERA_NS:
            start = b
        runs.append(b - start)
    assert max(runs) > 1_000_000_000 and n_reported > 10


def test_summary_reports_the_closest_approach(survey):
    out = survey.proc.stdout
    assert "closest approach of the hull" in out and "collision: none" in out
    data = json.loads(survey.json.read_text())
    names = [o.name for o in survey.scenario.world.objects] + [o.name for o in
                                                               survey.scenario.world.obstacles]
    assert list(data["closest_approach"]) == names and data["collision"] is False
    ref = hull_clearances(survey.scenario.world, load_hull(), survey.t, survey.eta)
    for a in ref:
        assert data["closest_approach"][a.name]["distance_m"] == pytest.approx(a.distance, abs=1e-4)
    # through the small section of the gate: closer than 0.25 m (it is 1.22 m wide, the hull
    # 0.72 m), the diver passes within 2 m
    assert 0.0 < data["closest_approach"]["gate"]["distance_m"] < 0.25
    assert 0.0 < data["closest_approach"]["diver"]["distance_m"] < 2.0


def test_the_same_seed_records_the_same_noisy_perception(tmp_path):
    """Two runs of a scenario with every imperfection on (one as processes, one composed) record
    the same perception messages; the noise is there, and the dropout window is empty."""
    bags = []
    for mode in ("processes", "composed"):
        bag = tmp_path / f"{mode}.mcap"
        r = sil(["--scenario", NOISY, "--record", bag, "--topics", "/odometry",
                 *[t.name for t in PERCEPTION_TOPICS]] + (["--composed"] if mode == "composed" else []),
                domain_for(f"test_sil_world::noisy::{mode}"), tmp_path)
        assert r.returncode == 0, r.stderr
        bags.append(read_topics(bag))
    a, b = bags
    for t in PERCEPTION_TOPICS:
        if t in (C.WORLD_MARKERS, C.PINGER_FREQUENCY):
            continue
        assert len(a[t.name]) == len(b[t.name]) > 50, t.name
        for x, y in zip(a[t.name], b[t.name]):
            assert x == y, t.name                        # rclpy messages compare by value
    sc = load_scenario(NOISY)
    t_bag, eta = read_track(tmp_path / "processes.mcap")
    pose = {int(round(t * 1e9)): e for t, e in zip(t_bag, eta)}
    exact = Perception(sc.world)
    noisy = Perception(sc.world, sc.perception.zones, sc.perception.realism, sc.perception.seed)
    differs = 0
    for m in a[C.PERCEPTION_GATE.name]:
        t_ns, poses = pose_array_from_msg(m)
        np.testing.assert_allclose(poses, noisy.observe(t_ns, pose[t_ns]).objects["gate"],
                                   atol=1e-9)
        truth = exact.observe(t_ns, pose[t_ns]).objects["gate"]
        differs += poses.shape != truth.shape or not np.allclose(poses, truth, atol=1e-3)
        if 3.0 <= t_ns / 1e9 < 4.0:
            assert poses.shape == (0, 4)                 # the dropout window
    assert differs > 0.8 * len(a[C.PERCEPTION_GATE.name])


def bad_world_scenario(tmp: Path, change) -> Path:
    world = yaml.safe_load((REPO / "config" / "worlds" / "robosub_2019.yaml").read_text())
    change(world)
    (tmp / "bad_world.yaml").write_text(yaml.safe_dump(world))
    sc = yaml.safe_load((REPO / "config" / "scenarios" / "robosub_survey.yaml").read_text())
    sc["world"] = "bad_world.yaml"
    (tmp / "sc.yaml").write_text(yaml.safe_dump(sc))
    return tmp / "sc.yaml"


@pytest.mark.parametrize("change, words", [
    (lambda w: w["buoys"][1].update(center_m=[10.38, 4.2]),
     "bad_world.yaml: buoys[1].center_m: expected shape (3,), got (2,)"),
    (lambda w: w["gate"].update(width_m=float("nan")), "bad_world.yaml: gate.width_m: must be finite"),
    (lambda w: w["buoys"][1].update(center_m=[11.8, 3.0, 1.5]),
     "bad_world.yaml: buoys[1]: buoy_2 overlaps buoy_1"),
    (lambda w: w["octagon"].update(center_m=[60.0, 0.0]), "bad_world.yaml: octagon: outside the basin"),
    (lambda w: w.update(currents=True), "bad_world.yaml: currents: unknown field"),
])
def test_bad_world_is_refused_before_anything_starts(request, tmp_path, change, words):
    scenario = bad_world_scenario(tmp_path, change)
    domain = domain_for(request.node.nodeid)
    r = sil(["--scenario", scenario], domain, tmp_path, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and lines[0].startswith("vortex-sil: error: "), r.stderr
    assert processes_in_domain(domain) == []


def test_a_collision_is_a_failed_run(request, tmp_path):
    """Issue 17, item 5: a route straight into the gate's right leg. vortex-sil exits with 6
    (EXIT_COLLISION) and names what the hull touched and when, in the summary, the JSON and
    the one-line error (before: 'COLLISION' in the summary and exit 0); the oracle of the
    contact is the core's hull_clearances on the recorded track."""
    from vortex_sim.sil import EXIT_COLLISION
    bag, js = tmp_path / "gate.mcap", tmp_path / "gate.json"
    # (the track is what the check reads: the perception emulator, outside the lockstep, may
    # publish one frame more than the recorder takes when a route run ends)
    proc = sil(["--scenario", REPO / "test" / "scenarios" / "robosub_into_the_gate.yaml",
                "--record", bag, "--json", js, "--topics", C.ODOMETRY.name, C.CLOCK.name,
                "--composed"],
               domain_for(request.node.nodeid), tmp_path)
    assert proc.returncode == EXIT_COLLISION, proc.stderr
    t, eta = read_track(bag)
    gate = next(a for a in hull_clearances(load_scenario(
        REPO / "test" / "scenarios" / "robosub_into_the_gate.yaml").world, load_hull(), t, eta)
        if a.name == "gate")
    assert gate.reached_at is not None
    errors = [ln for ln in proc.stderr.splitlines() if ": error: " in ln]
    assert errors == [f"vortex-sil: error: collision: the hull touched gate at "
                      f"{gate.reached_at:.1f} s"], proc.stderr
    assert "collision: yes, with gate" in proc.stdout
    data = json.loads(js.read_text())
    assert data["collision"] is True and data["closest_approach"]["gate"]["collision"] is True
    import shutil
    shutil.rmtree(proc.stderr.strip().rsplit(": ", 1)[-1], ignore_errors=True)
