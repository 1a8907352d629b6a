"""A mission SIL run repeats (vortex_sim/lockstep.py): the same scenario run composed alone,
then in processes and composed at the same time (each loading the machine for the other),
records the same odometry bit for bit in all three runs; and the in-process mission loop agrees
with SIL on the outcome, the order of the states and each state's start."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO
from rosutil import domain_for, processes_in_domain
from vortex_msgs_py import contract as C
from vortex_msgs_py.bag import read_raw
from vortex_msgs_py.cdr import odometry_from_cdr
from vortex_sim.bag_metrics import read_mission
from vortex_sim.mission_loop import run_mission_loop
from vortex_sim.perception import PerceptionSettings
from vortex_sim.scenario import load_scenario

#: The gate: a complete mission of about 42 s of sim time.
SCENARIO = REPO / "test" / "scenarios" / "mission_gate.yaml"
BIN = Path(sys.executable).parent
#: What the checks read (the composed runs' recorder keeps up more easily with fewer topics).
RECORDED = [C.ODOMETRY.name, C.MISSION_STATE.name, C.CONTROL_MODE.name, C.RISK_STATE.name]


class Run:
    """A vortex-sil run of SCENARIO, started (``start``) and waited for (``finish``)."""

    def __init__(self, tmp: Path, name: str, mode: str) -> None:
        self.dir = tmp / name
        self.dir.mkdir()
        self.bag = self.dir / "run.mcap"
        self.domain = domain_for(f"sil_repeat::{name}")
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain), ROS_LOG_DIR=str(self.dir / "log"),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", TMPDIR=str(self.dir))
        self.proc = subprocess.Popen(
            [str(BIN / "vortex-sil"), "--scenario", str(SCENARIO), mode, "--record",
             str(self.bag), "--topics", *RECORDED, "--keep-run-dir"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)

    def finish(self) -> "Run":
        self.stdout, self.stderr = self.proc.communicate(timeout=600)
        self.returncode = self.proc.returncode
        self.left = processes_in_domain(self.domain)
        stats = sorted(self.dir.glob("vortex-sil-*/stats/simulator.json"))
        self.simulator = json.loads(stats[-1].read_text()) if stats else {}
        return self


def odometry_bits(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    """(stamps (N,) [ns], the bits of (eta, nu) (N, 12)) of a bag's /odometry, one row per stamp
    (every copy of a resent first step must be the same)."""
    rows: dict[int, np.ndarray] = {}
    for _topic, _type, _t, data in read_raw(bag, [C.ODOMETRY.name]):
        o = odometry_from_cdr(data)
        bits = np.concatenate([o.eta, o.nu]).view(np.uint64)
        if o.t_ns in rows:
            assert np.array_equal(rows[o.t_ns], bits), f"two odometries at {o.t_ns} ns"
        rows[o.t_ns] = bits
    stamps = np.array(sorted(rows), dtype=np.int64)
    return stamps, np.array([rows[int(k)] for k in stamps])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Composed alone; then processes and composed at once (each loads the machine for the
    other). (The run alone is composed: a third of the CPU of the processes run. A processes
    run alone too would cost a fourth run: the processes run under load is compared with the
    composed run alone instead, which holds it to the same bits across the two ways.)"""
    tmp = tmp_path_factory.mktemp("sil_repeat")
    out = {"composed": Run(tmp, "composed", "--composed").finish()}
    a, b = Run(tmp, "processes_loaded", "--processes"), Run(tmp, "composed_loaded", "--composed")
    out["processes_loaded"], out["composed_loaded"] = a.finish(), b.finish()
    return out


def test_every_run_completes_the_mission_in_lockstep_rounds(runs):
    for name, r in runs.items():
        assert r.returncode == 0, (name, r.stdout[-2000:] + r.stderr[-2000:])
        assert "mission: MissionComplete" in r.stdout and "0 lost" in r.stdout, (name, r.stdout)
        assert r.left == [], (name, r.left)
        # a round at every camera frame (0.1 s) of the run, none of them degraded
        steps = r.simulator["steps"]
        assert r.simulator["lockstep_rounds"] == (steps - 1) // 5 + 1, (name, r.simulator)
        assert r.simulator["lockstep_degraded"] is None


@pytest.mark.parametrize("loaded", ["processes_loaded", "composed_loaded"])
def test_a_run_under_load_records_the_same_odometry_bit_for_bit(runs, loaded):
    """Processes under load, and composed under load, against composed alone."""
    t_alone, bits_alone = odometry_bits(runs["composed"].bag)
    t_loaded, bits_loaded = odometry_bits(runs[loaded].bag)
    assert len(t_alone) > 2000
    np.testing.assert_array_equal(t_loaded, t_alone)
    differ = np.flatnonzero(np.any(bits_loaded != bits_alone, axis=1))
    assert differ.size == 0, f"{differ.size} odometries differ, the first at {t_alone[differ[0]]} ns"
    assert [s for _, s in read_mission(runs["composed"].bag).states] == \
        [s for _, s in read_mission(runs[loaded].bag).states]


def test_the_in_process_mission_loop_agrees_with_sil(runs):
    """The outcome, the order of the states and each state's start within one camera period
    (the loop ticks the supervisor at the camera frames; SIL holds the chain for the round)."""
    sc = load_scenario(SCENARIO)
    loop = run_mission_loop(sc)
    sil = read_mission(runs["processes_loaded"].bag).states
    period = 1.0 / (sc.perception or PerceptionSettings()).camera_rate_hz
    assert loop.outcome == "MissionComplete" and sil[-1][1] == loop.outcome
    assert [s for _, s in sil] == [s for _, s in loop.states]
    starts = np.array([t for t, _ in sil]) - np.array([t for t, _ in loop.states])
    assert np.abs(starts).max() <= period + 1e-9, list(zip([s for _, s in sil], starts))
