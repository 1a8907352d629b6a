"""config/vehicle.yaml and its loader: the thesis's numbers, and refusal of bad files."""
import copy

import numpy as np
import pytest
import yaml

from vortex_common.config import ConfigError
from vortex_control.vehicle import load_vehicle, vehicle_from_dict

from conftest import REPO


@pytest.fixture()
def raw():
    return yaml.safe_load((REPO / "config" / "vehicle.yaml").read_text())


def test_thesis_numbers(vehicle):
    # (4.7) = M_RB + M_A of sec. 4.3-4.4; (4.8) D; W = 163.4 N; T200 limits of table 3.1
    M_RB = np.diag([16.66, 16.66, 16.66, 0.809, 0.878, 1.57])
    M_RB[3, 4] = M_RB[4, 3] = 0.003
    M_RB[3, 5] = M_RB[5, 3] = 0.015
    M_RB[4, 5] = M_RB[5, 4] = 0.063
    M_A = np.diag([6.82, 6.82, 53.0, 1.852, 1.852, 0.46])
    np.testing.assert_allclose(vehicle.M, M_RB + M_A, atol=0.01)
    # D11 = (m + A11)/T_surge with T_surge = 2 s, D33 with T_heave = 5 s, D66 with T_yaw = 1 s
    np.testing.assert_allclose(np.diag(vehicle.D)[[0, 1, 2, 5]],
                               [23.48 / 2, 23.48 / 2, 69.66 / 5, 2.03 / 1], atol=0.01)
    assert vehicle.W == pytest.approx(16.66 * 9.81, abs=0.1)
    assert vehicle.thrusters.T.shape == (6, 8)
    assert np.all(vehicle.thrusters.f_max == 34.8) and np.all(vehicle.thrusters.f_min == -29.4)
    assert vehicle.thrusters.time_constant == 0.4
    assert vehicle.metacentric_height == pytest.approx(0.05)
    np.testing.assert_array_equal(vehicle.M3, vehicle.M[np.ix_([0, 1, 5], [0, 1, 5])])


def test_arrays_are_read_only(vehicle):
    with pytest.raises(ValueError):
        vehicle.M[0, 0] = 1.0
    with pytest.raises(ValueError):
        vehicle.thrusters.T[0, 0] = 1.0


def test_model_error_scales_M_and_D(vehicle):
    heavy = vehicle.with_model_error(0.5)
    np.testing.assert_allclose(heavy.M, 1.5 * vehicle.M)
    np.testing.assert_allclose(heavy.D, 1.5 * vehicle.D)
    np.testing.assert_array_equal(heavy.thrusters.T, vehicle.thrusters.T)
    with pytest.raises(ConfigError, match="alpha"):
        vehicle.with_model_error(-1.0)


def _set(d, path, value):
    node = d
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value


@pytest.mark.parametrize("path, value, message", [
    (("mass_matrix",), [[1.0] * 6] * 5, r"mass_matrix: expected shape \(6, 6\)"),
    (("mass_matrix",), (np.eye(6) + np.triu(np.ones((6, 6)), 1)).tolist(), "mass_matrix: must be symmetric"),
    (("mass_matrix",), (-np.eye(6)).tolist(), "mass_matrix: must be positive definite"),
    (("damping_matrix",), (-np.eye(6)).tolist(), "damping_matrix: must be positive semi-definite"),
    (("damping_matrix",), [[float("nan")] * 6] * 6, "damping_matrix: contains NaN"),
    (("thrusters", "configuration_matrix"), np.zeros((6, 8)).tolist(), "rank 0 < 6"),
    (("thrusters", "configuration_matrix"), [[1.0] * 8] * 6, "rank 1 < 6"),
    (("thrusters", "configuration_matrix"), [[1.0] * 8] * 5, r"configuration_matrix: expected shape \(6, 8\)"),
    (("thrusters", "force_min_N"), 40.0, "force_min_N: must be < force_max_N"),
    (("thrusters", "force_max_N"), "a lot", "force_max_N: expected a number"),
    (("thrusters", "time_constant_s"), 0.0, "time_constant_s: must be > 0"),
    (("weight_N",), -1.0, "weight_N: must be > 0"),
    (("center_of_buoyancy_m",), [0.0, 0.0], r"center_of_buoyancy_m: expected shape \(3,\)"),
])
def test_bad_fields_are_refused_by_name(raw, path, value, message):
    bad = copy.deepcopy(raw)
    _set(bad, path, value)
    with pytest.raises(ConfigError, match=message):
        vehicle_from_dict(bad, "vehicle.yaml")


def test_missing_field_named(raw):
    del raw["thrusters"]["force_max_N"]
    with pytest.raises(ConfigError, match="missing field 'force_max_N'"):
        vehicle_from_dict(raw, "vehicle.yaml")


def test_unreadable_and_invalid_files(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_vehicle(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("mass_matrix: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_vehicle(bad)
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="expected a mapping"):
        load_vehicle(bad)
