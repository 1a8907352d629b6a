"""vortex_sim.faults and the plant's thruster faults: the scenario field is checked entry by
entry, the schedule fires each fault once at its step, and a failed thruster's force follows
closed forms (the first-order lag to zero, to the derated limit, or held)."""
import math

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from vortex_common.config import ConfigError
from vortex_sim.faults import FaultSchedule, ThrusterFault, describe, faults_from_list
from vortex_sim.model import PlantParams, VehicleModel
from vortex_sim.scenario import load_scenario, scenario_from_dict

BASE = {"waypoints": [[0, 0], [5, 0]], "depth_m": 1.0}
NS = 1_000_000_000


def test_faults_from_a_scenario_file(tmp_path):
    data = dict(BASE, thruster_faults=[
        {"index": 3, "at_s": 20, "kind": "dead"},
        {"index": 1, "at_s": 5.0, "kind": "derated", "factor": 0.5, "reported": False},
        {"index": 2, "at_s": 8.0, "kind": "stuck", "value": -4.0},
        {"index": 4, "at_s": 9.0, "kind": "stuck"}])
    path = tmp_path / "f.yaml"
    path.write_text(yaml.safe_dump(data))
    sc = load_scenario(path)
    assert sc.thruster_faults == (
        ThrusterFault(3, 20.0, "dead"), ThrusterFault(1, 5.0, "derated", factor=0.5, reported=False),
        ThrusterFault(2, 8.0, "stuck", value=-4.0), ThrusterFault(4, 9.0, "stuck"))
    assert [f.health for f in sc.thruster_faults] == [0.0, 0.5, 0.0, 0.0]
    assert describe(sc.thruster_faults[1]) == "thruster 1 derated to 50 % at 5.00 s (not reported)"
    assert load_scenario("path_a").thruster_faults == ()


@pytest.mark.parametrize("entry, message", [
    ({"index": 3, "at_s": 2}, r"thruster_faults\[0\]: missing field 'kind'"),
    ({"at_s": 2, "kind": "dead"}, "missing field 'index'"),
    ({"index": 3, "at_s": 2, "kind": "gone"}, r"\.kind: expected one of dead, stuck, derated"),
    ({"index": -1, "at_s": 2, "kind": "dead"}, r"\.index: expected a thruster index >= 0"),
    ({"index": 1.5, "at_s": 2, "kind": "dead"}, r"\.index: expected a thruster index"),
    ({"index": True, "at_s": 2, "kind": "dead"}, r"\.index: expected a thruster index"),
    ({"index": 1, "at_s": -2, "kind": "dead"}, r"\.at_s: must be >= 0"),
    ({"index": 1, "at_s": "soon", "kind": "dead"}, r"\.at_s: expected a number"),
    ({"index": 1, "at_s": 2, "kind": "dead", "factor": 0.5}, r"\.factor: only for kind derated"),
    ({"index": 1, "at_s": 2, "kind": "derated"}, "needs 'factor'"),
    ({"index": 1, "at_s": 2, "kind": "derated", "factor": 1.0}, r"\.factor: must be < 1"),
    ({"index": 1, "at_s": 2, "kind": "derated", "factor": 0.0}, r"\.factor: must be > 0"),
    ({"index": 1, "at_s": 2, "kind": "dead", "value": 3.0}, r"\.value: only for kind stuck"),
    ({"index": 1, "at_s": 2, "kind": "stuck", "value": "x"}, r"\.value: expected a number"),
    ({"index": 1, "at_s": 2, "kind": "dead", "reported": "yes"}, r"\.reported: expected true"),
    ({"index": 1, "at_s": 2, "kind": "dead", "when": 3}, "unknown field 'when'"),
    ("dead", r"thruster_faults\[0\]: expected a mapping"),
])
def test_bad_fault_entries_are_refused_by_field(entry, message):
    with pytest.raises(ConfigError, match=message):
        scenario_from_dict(dict(BASE, thruster_faults=[entry]), "bad.yaml")
    with pytest.raises(ConfigError, match="thruster_faults: expected a list"):
        faults_from_list({"index": 1}, "bad.yaml")


def test_index_is_checked_against_the_vehicle():
    faults = faults_from_list([{"index": 2, "at_s": 1, "kind": "dead"},
                               {"index": 8, "at_s": 1, "kind": "dead"}], "f.yaml")
    with pytest.raises(ConfigError, match=r"f.yaml: thruster_faults\[1\].index: thruster 8 is "
                                          r"out of range 0..7"):
        FaultSchedule(faults, 8, "f.yaml")


def test_schedule_fires_each_fault_once_at_its_step():
    faults = faults_from_list([{"index": 4, "at_s": 0.05, "kind": "dead"},
                               {"index": 1, "at_s": 0.02, "kind": "derated", "factor": 0.3},
                               {"index": 2, "at_s": 0.05, "kind": "stuck", "reported": False}],
                              "f.yaml")
    s = FaultSchedule(faults, 8)
    fired = {k: s.due(k * 20_000_000) for k in range(6)}
    assert [f.index for f in fired[1]] == [1]                    # at 0.02 s exactly
    assert [f.index for f in fired[3]] == [4, 2]                 # 0.06 >= 0.05, file order
    assert all(not fired[k] for k in (0, 2, 4, 5))               # once each
    assert_allclose(s.reported, [1, 0.3, 1, 1, 0, 1, 1, 1])     # the stuck one was not reported


def plant_model(vehicle, **kw):
    return VehicleModel(PlantParams.from_vehicle(vehicle, **kw), eta0=np.zeros(6))


def test_dead_thruster_force_decays_with_the_lag(vehicle):
    # f_dot = (0 - f) / T_thr once dead, whatever it is commanded: f(t) = f0 exp(-t / T_thr)
    model = plant_model(vehicle)
    u = np.array([20.0, 5.0, 0, 0, 0, 0, 0, 0])
    for _ in range(200):                                         # settle (4 s = 10 T_thr)
        model.step(u, 0.02)
    f0 = model.forces[0]
    assert_allclose(f0, 20.0, rtol=1e-4)
    model.set_thruster_fault(0, limit=0.0)
    tc = vehicle.thrusters.time_constant
    for k in range(1, 51):
        model.step(u, 0.02)
        assert_allclose(model.forces[0], f0 * math.exp(-0.02 * k / tc), rtol=1e-6)
    assert_allclose(model.forces[1], 5.0, rtol=1e-4)             # the others unchanged


def test_derated_and_stuck_thrusters(vehicle):
    th = vehicle.thrusters
    model = plant_model(vehicle, thruster_lag=False)
    model.set_thruster_fault(1, limit=0.25)
    model.set_thruster_fault(2, stuck=-7.5)
    for u1 in (30.0, -30.0, 5.0):
        model.step(np.array([0, u1, 12.0, 0, 0, 0, 0, 0]), 0.02)
        assert_allclose(model.forces[1], np.clip(u1, 0.25 * th.f_min[1], 0.25 * th.f_max[1]))
        assert model.forces[2] == -7.5
    with pytest.raises(ValueError, match="either limit or stuck"):
        model.set_thruster_fault(0)
    with pytest.raises(ValueError, match=r"limit: must be in \[0, 1\]"):
        model.set_thruster_fault(0, limit=1.5)
    with pytest.raises(ValueError, match="out of range"):
        model.set_thruster_fault(8, limit=0.0)


def test_stuck_without_value_holds_the_force_it_had(vehicle):
    model = plant_model(vehicle)
    for _ in range(100):
        model.step(np.full(8, 3.0), 0.02)
    had = model.forces[5]
    FaultSchedule.apply(ThrusterFault(5, 0.0, "stuck"), model)
    for _ in range(100):
        model.step(np.full(8, -20.0), 0.02)
    assert_allclose(model.forces[5], had, rtol=1e-9)            # held (the lag settles at it)
    assert model.forces[4] < -19.0                               # the others follow
