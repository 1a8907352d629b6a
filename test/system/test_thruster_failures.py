"""A thruster failing mid-run, end to end: paths A and B with each of the eight thrusters dying at
20 s (reported on /thrusters/health, and not reported: the failure detector must find it), in
the in-process loop (the same cores as the nodes; the sweep takes 16 + 9 runs), and the ROS path
in SIL (composed and as processes) on the short test path, checked against the in-process loop.

Stated bounds (docs/allocation.md, "Failing mid-run"): every run finishes the path; cross-track error at
most 0.25 m on path A (healthy 0.165) and 0.50 m on path B (healthy 0.391); an unreported dead
horizontal thruster is found within 6 s, and no other thruster is.
"""
from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from rosutil import domain_for
from vortex_msgs_py import contract as C
from vortex_sim.bag_metrics import read_run
from vortex_sim.closed_loop import run_closed_loop
from vortex_sim.faults import ThrusterFault
from vortex_sim.scenario import load_scenario
from conftest import REPO

BIN = Path(sys.executable).parent
AT = 20.0
BOUND = {"path_a": 0.25, "path_b": 0.50}
DETECT_WITHIN_S = 6.0
HORIZONTAL = (0, 3, 4, 7)


@pytest.fixture(scope="module")
def scenarios():
    return {name: load_scenario(name) for name in BOUND}


def failing(sc, j, reported, kind="dead"):
    return run_closed_loop(dataclasses.replace(
        sc, thruster_faults=(ThrusterFault(j, AT, kind, reported=reported),)))


def finished(r, name):
    m = r.metrics
    assert r.t_finish is not None, "the path was not finished"
    assert m["final_position_error_m"] < 0.05
    assert m["cross_track_max_m"] <= BOUND[name], m["cross_track_max_m"]
    assert m["depth_error_max_m"] < 0.05


@pytest.mark.parametrize("name", list(BOUND))
@pytest.mark.parametrize("j", range(8))
def test_reported_failure_mid_run(scenarios, name, j):
    r = failing(scenarios[name], j, reported=True)
    finished(r, name)
    k = int(np.searchsorted(r.t, AT - 1e-9))
    assert np.all(r.health[:k] == 1.0)
    assert np.all(r.health[k:, j] == 0.0)                      # from the step it happened
    assert np.all(r.f_cmd[k:, j] == 0.0) and np.any(r.f_cmd[:k, j] != 0.0)
    assert r.detected == []                                    # reported: nothing to find


@pytest.mark.parametrize("name, j", [(n, j) for n in BOUND for j in HORIZONTAL])
def test_unreported_failure_is_found_in_time(scenarios, name, j):
    r = failing(scenarios[name], j, reported=False)
    finished(r, name)
    assert [k for _, k in r.detected] == [j]
    t_found = r.detected[0][0]
    assert AT < t_found <= AT + DETECT_WITHIN_S, t_found
    k = int(np.searchsorted(r.t, t_found - 1e-9))
    assert np.all(r.f_cmd[k:, j] == 0.0)                       # not commanded from then on
    assert np.all(r.health[:k] == 1.0)


def test_unreported_idle_vertical_failure_harms_nothing(scenarios):
    # the vertical thrusters idle at constant depth: the failure neither shows nor matters
    r = failing(scenarios["path_a"], 1, reported=False)
    finished(r, "path_a")
    assert r.detected == []


# ----------------------------------------------------------------------------- SIL
def sil(scenario, mode, tmp_path, request):
    """Run vortex-sil; returns the bag, the process and each node's counters (stats files)."""
    bag = tmp_path / f"{mode}.mcap"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_for(request.node.nodeid)),
               ROS_LOG_DIR=str(tmp_path / "log"), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    p = subprocess.run([str(BIN / "vortex-sil"), "--scenario", str(scenario), "--record",
                        str(bag), f"--{mode}", "--keep-run-dir"], capture_output=True,
                       text=True, timeout=180, env=env)
    assert p.returncode == 0, p.stderr
    run_dir = Path(p.stderr.strip().splitlines()[-1].rsplit(": ", 1)[1])
    stats = {f.stem: json.loads(f.read_text()) for f in (run_dir / "stats").glob("*.json")}
    shutil.rmtree(run_dir, ignore_errors=True)
    return bag, p, stats


def recorded_everything(p) -> bool:
    """Whether the recorder lost nothing (under load it can match late: docs/design.md, "rclpy
    and Fast DDS")."""
    return " 0 lost" in p.stdout


def health_reports(bag):
    from vortex_msgs_py.convert import health_from_msg
    out = []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == C.HEALTH.name]
        for conn, _t, raw in reader.messages(connections=conns):
            from rclpy.serialization import deserialize_message
            out.append(health_from_msg(deserialize_message(raw, C.HEALTH.msg_type), 8))
    return out


def same_trajectory(bag, inprocess):
    """The recorded odometry equals the in-process loop's at every stamp recorded (a recorder
    that joined late under load may miss the first few: docs/design.md, "rclpy and Fast DDS")."""
    r = read_run(bag)
    idx = np.round(r.t / 0.02).astype(int)
    keep = idx < len(inprocess.t)
    assert np.sum(keep & (r.t > 8.0)) > 500               # from the failure on, at least
    np.testing.assert_allclose(r.eta[keep], inprocess.eta[idx[keep]], rtol=0, atol=1e-9)
    return r


@pytest.mark.parametrize("mode", ["composed", "processes"])
def test_sil_reported_failure(request, tmp_path, mode):
    scenario = REPO / "test" / "scenarios" / "fault_reported.yaml"
    bag, p, stats = sil(scenario, mode, tmp_path, request)
    inprocess = run_closed_loop(load_scenario(scenario))
    # the simulator reported it on /thrusters/health, the allocator took it at that step
    assert stats["simulator"]["published"][C.HEALTH.name] == 1
    assert stats["simulator"]["thruster_faults"] == [[8.0, "thruster 0 dead at 8.00 s (reported)"]]
    assert stats["thrust_allocator"]["received"][C.HEALTH.name] >= 1
    (t_ns, health), = stats["thrust_allocator"]["health_changes"]
    assert health == [0, 1, 1, 1, 1, 1, 1, 1]
    if recorded_everything(p):
        reports = health_reports(bag)
        assert [(s, t) for s, t, _ in reports] == [("simulator", 8 * 10**9)]
        np.testing.assert_array_equal(reports[0][2], [0, 1, 1, 1, 1, 1, 1, 1])
    r = same_trajectory(bag, inprocess)
    # Forces carry no stamp (their log time is the recorder's latest, off when it lags): in
    # publication order, thruster 0 is exactly 0 from the fault's step (400) to the end.
    f0 = r.forces[:, 0]
    first = int(np.argmax(f0 == 0.0))
    assert first > 0 and np.all(f0[first:] == 0.0)
    assert len(f0) - first >= 0.95 * np.sum(r.t >= 8.0 - 1e-9)       # the steps after it
    np.testing.assert_array_equal(inprocess.f_cmd[400:, 0], 0.0)
    assert "path finished" in p.stdout


def test_sil_unreported_failure_is_found_by_the_allocator(request, tmp_path):
    scenario = REPO / "test" / "scenarios" / "fault_unreported.yaml"
    bag, p, stats = sil(scenario, "composed", tmp_path, request)
    inprocess = run_closed_loop(load_scenario(scenario))
    (t_ns, j), = stats["thrust_allocator"]["detections"]
    assert j == 7 and 8.0 < t_ns / 1e9 <= 8.0 + DETECT_WITHIN_S
    assert [(t, k) for t, k in inprocess.detected] == [(pytest.approx(t_ns / 1e9), 7)]
    assert stats["thrust_allocator"]["published"][C.HEALTH.name] == 1
    assert "thruster_faults" in stats["simulator"]
    assert C.HEALTH.name not in stats["simulator"]["published"]        # it was not reported
    if recorded_everything(p):
        reports = health_reports(bag)
        assert len(reports) == 1
        source, t_rep, factors = reports[0]
        assert (source, t_rep) == ("thrust_allocator", t_ns)
        np.testing.assert_array_equal(factors, [1, 1, 1, 1, 1, 1, 1, 0])
    same_trajectory(bag, inprocess)
