"""Scenario and tuning files: shipped ones load, mistakes are refused with the field named."""
import math

import numpy as np
import pytest
import yaml

from vortex_common.config import ConfigError
from vortex_sim.scenario import load_scenario, load_tuning, scenario_from_dict

from conftest import REPO


@pytest.mark.parametrize("name", ["path_a", "path_b", "robustness"])
def test_shipped_scenarios_load(name):
    sc = load_scenario(name)
    assert sc.name == name
    assert sc.waypoints.shape[1] == 2 and len(sc.waypoints) >= 2
    assert sc.tuning.dt == pytest.approx(0.02)
    chord = sc.waypoints[1] - sc.waypoints[0]
    assert sc.eta0[5] == pytest.approx(math.atan2(chord[1], chord[0]))


def test_thesis_tunings_in_scenarios():
    a = load_scenario("path_a").tuning       # sec. 7.1.1 first tuning
    assert (a.speed.u_max, a.speed.a_max, a.lam, a.mu) == (0.5, 0.2, 0.35, 0.0)
    r = load_scenario("robustness")          # sec. 7.2 tuning, alpha = +0.5
    assert (r.tuning.speed.u_max, r.tuning.speed.a_max, r.tuning.lam, r.tuning.mu) == (0.2, 0.05, 0.8, 0.02)
    assert r.alpha == 0.5


def test_tuning_file_is_ros_params_format():
    data = yaml.safe_load((REPO / "config" / "tuning.yaml").read_text())
    for node, section in data.items():
        assert set(section) == {"ros__parameters"}, node
        for key, value in section["ros__parameters"].items():
            # rclpy refuses an int where a double is declared: floats are written as floats
            if key not in ("substeps", "priority", "failure_detection"):
                assert isinstance(value, float) or (isinstance(value, list) and
                                                    all(isinstance(v, float) for v in value)), key
    t = load_tuning()
    assert np.diag(t.gains.K1).shape == (3,)


def test_replace_tuning_and_override():
    sc = load_scenario("path_a")
    sc2 = sc.replace_tuning(guidance={"mu": 0.03}, controller={"Ki": [1.0, 1.0, 0.1]})
    assert sc2.tuning.mu == 0.03 and sc.tuning.mu == 0.0
    np.testing.assert_array_equal(np.diag(sc2.tuning.gains.Ki), [1.0, 1.0, 0.1])


BASE = {"waypoints": [[0, 0], [5, 0]], "depth_m": 1.0}


@pytest.mark.parametrize("change, message", [
    ({"waypoints": [[0, 0]]}, "waypoints: expected a list of at least 2"),
    ({"waypoints": [[0, 0], [0, 0]]}, r"waypoints\[1\]: coincides"),
    ({"waypoints": [[0, 0], [1, float("nan")]]}, "waypoints: contains NaN"),
    ({"waypoints": [[0, 0, 0], [1, 1, 1]]}, r"waypoints: expected shape"),
    ({"depth_m": -1.0}, "depth_m: must be >= 0"),
    ({"model_error_alpha": 2.0}, "model_error_alpha: must be <= 0.9"),
    ({"bias": [1, 2, 3]}, r"bias: expected shape \(6,\)"),
    ({"duration_s": 0.0}, "duration_s: must be > 0"),
    ({"bias_slow": [1, 0, 0, 0, 0, 0]}, "bias_period_s: must be > 0"),
    ({"bias_slow": [1, 0, 0]}, r"bias_slow: expected shape \(6,\)"),
    ({"thruster_time_constant_s": -0.1}, "thruster_time_constant_s: must be >= 0"),
    ({"thruster_time_constant_s": "slow"}, "thruster_time_constant_s: expected a number"),
    ({"speed": 3}, "unknown field 'speed'"),
    ({"start": {"yaw": 3}}, "start: unknown field 'yaw'"),
    ({"tuning": {"guidance": {"u_maxx": 1.0}}}, "tuning.guidance: unknown field 'u_maxx'"),
    ({"tuning": {"planner": {}}}, "unknown node 'planner'"),
    ({"tuning": {"guidance": {"u_max": -1.0}}}, "u_max"),
    ({"tuning": {"path_generator": {"lambda": 0.0}}}, "lambda: must be > 0"),
    ({"tuning": {"controller": {"K1": [1.0, 1.0]}}}, r"controller.K1: expected shape \(3,\)"),
    ({"tuning": {"controller": {"kappa": "x"}}}, "kappa: expected a number"),
    ({"tuning": {"simulator": {"substeps": 0}}}, "substeps"),
    # what path generation would refuse at run time (issue 9, item 5): at start, by index
    ({"waypoints": [[0, 0], [5, 0], [10, 0], [5, 0], [5, 5]]},
     r"waypoints\[3\]: waypoint 3 \(5, 0\): the tangent .* vanishes"),
    ({"waypoints": [[0, 0], [5, 0], [5.1, 0]], "tuning": {"path_generator": {"lambda": 0.5}}},
     r"waypoints\[2\]: .*lambda = 0.5 too large for this spacing"),
    # a finite waypoint the path generator would refuse (issue 21, item 4)
    ({"waypoints": [[0, 0], [5, 0], [1e9, 0]]},
     r"waypoints\[2\]: \[1000000000.0, 0.0\] is beyond the \+-100000 m"),
    ({"tuning": {"thrust_allocator": {"priority": "yaw > surge"}}},
     "thrust_allocator.priority: every DOF must be in a level"),
    ({"tuning": {"thrust_allocator": {"dof_weights": [1.0, -1.0, 1.0, 1.0, 1.0, 1.0]}}},
     "thrust_allocator.dof_weights"),
    ({"tuning": {"thrust_allocator": {"thruster_weights": [1.0, 0.0]}}},
     "thrust_allocator.thruster_weights: must be finite and > 0"),
])
def test_bad_scenarios_refused_by_field(change, message):
    data = dict(BASE, **change)
    with pytest.raises(ConfigError, match=message):
        scenario_from_dict(data, "bad.yaml")


def test_missing_scenario_file():
    with pytest.raises(ConfigError, match="no such file"):
        load_scenario("does_not_exist")


# ----------------------------------------------------------------------------- worlds
WORLD = {"world": "robosub_2019", "waypoints": [[0, 0], [4.5, -0.4]], "depth_m": 1.5}


def test_survey_scenario_has_its_world_and_starts_at_the_dock():
    sc = load_scenario("robosub_survey")
    assert sc.world is not None and sc.world.name == "robosub_2019"
    lp = sc.world.dock.launch_point
    np.testing.assert_allclose(sc.eta0, [lp[0], lp[1], sc.depth, 0.0, 0.0,
                                         sc.world.start_yaw("heads")])
    assert sc.perception is not None and not sc.perception.realism.active
    assert load_scenario("path_a").world is None


@pytest.mark.parametrize("flip", ["heads", "tails"])
def test_coin_flip_start(flip):
    sc = scenario_from_dict(dict(WORLD, start={"coin_flip": flip}), "s.yaml")
    assert sc.eta0[5] == pytest.approx(sc.world.start_yaw(flip))
    np.testing.assert_allclose(sc.eta0[:3], [0.0, 0.0, 1.5])           # launch point, depth_m
    sc = scenario_from_dict(dict(WORLD, start={"coin_flip": flip, "position_m": [0.5, 0.2, 1.0]}),
                            "s.yaml")
    np.testing.assert_allclose(sc.eta0[:3], [0.5, 0.2, 1.0])


def test_a_world_next_to_the_scenario_file(tmp_path):
    (tmp_path / "mine.yaml").write_text((REPO / "config" / "worlds" / "robosub_2019.yaml").read_text())
    sc_file = tmp_path / "s.yaml"
    sc_file.write_text(yaml.safe_dump(dict(WORLD, world="mine.yaml")))
    assert load_scenario(sc_file).world.source == str(tmp_path / "mine.yaml")


@pytest.mark.parametrize("change, message", [
    ({"start": {"coin_flip": "edge"}}, "start.coin_flip: 'edge' is not one of heads, tails"),
    ({"start": {"coin_flip": "heads", "yaw_deg": 3.0}}, "give coin_flip or yaw_deg, not both"),
    ({"world": None, "start": {"coin_flip": "heads"}}, "start.coin_flip: needs a world"),
    ({"world": None, "perception": {"seed": 1}}, "perception: needs a world"),
    ({"world": "atlantis"}, "bad.yaml: world: worlds/atlantis.yaml: no such file"),
    ({"world": 3}, "world: expected a world name or file"),
    ({"perception": {"seed": 1.5}}, "perception.seed: expected an integer"),
    ({"perception": {"noise": 1.0}}, "perception.noise: unknown field"),
])
def test_bad_world_fields_refused(change, message):
    with pytest.raises(ConfigError, match=message):
        scenario_from_dict(dict(WORLD, **change), "bad.yaml")


def test_thruster_time_constant_field():
    assert scenario_from_dict(BASE, "a.yaml").thruster_time_constant is None   # the vehicle's
    assert scenario_from_dict(dict(BASE, thruster_time_constant_s=0.1), "a.yaml").thruster_time_constant == 0.1
