"""vortex_control.failure_detector on the 6-DOF plant of vortex_sim.model driven open loop by random
smooth thruster commands: a failed thruster (dead or stuck) is found, and only it; a healthy
plant is never flagged, also with model error (7.1), biases (one along a thruster's own column),
odometry noise, or an idle failed thruster."""
import math

import numpy as np
import pytest

from vortex_control.failure_detector import (DetectorError, DetectorParams, FailureDetector,
                                             MAX_GAP_S)
from vortex_sim.model import PlantParams, VehicleModel

DT = 0.02
NOISE = np.array([0.005, 0.002])       # the configured odometry velocity noise [m/s, rad/s]


def drive(vehicle, seconds, *, fail=None, alpha=0.0, bias=None, bias_slow=None, period=0.0,
          noise=None, idle=(), seed=0, params=DetectorParams()):
    """Random commands (a new target every second, approached smoothly; the vertical
    thrusters at half the range) into the plant; returns [(t, thruster)] found and the detector.
    ``fail`` = (thruster, at [s], "dead" | "stuck"): a stuck one holds 5 N."""
    rng = np.random.default_rng(seed)
    plant = VehicleModel(PlantParams.from_vehicle(vehicle, alpha=alpha, bias=bias,
                                                  bias_slow=bias_slow, bias_period=period),
                         eta0=np.zeros(6))
    det = FailureDetector(vehicle, params)
    found, u, target = [], np.zeros(8), np.zeros(8)
    for k in range(int(round(seconds / DT))):
        t = k * DT
        if fail is not None and abs(t - fail[1]) < DT / 2:
            if fail[2] == "dead":
                plant.set_thruster_fault(fail[0], limit=0.0)
            else:
                plant.set_thruster_fault(fail[0], stuck=5.0)
        if k % 50 == 0:
            target = rng.uniform(-12.0, 12.0, 8)
            target[[1, 2, 5, 6]] *= 0.5
            target[list(idle)] = 0.0
        u = u + 0.1 * (target - u)
        x = plant.x
        nu = x[6:12] + (rng.normal(size=6) * np.repeat(noise, 3) if noise is not None else 0.0)
        found += [(t, j) for j in det.update(t, x[:6], nu)]
        det.command(u)
        plant.step(u, DT)
    return found, det


@pytest.mark.parametrize("j", [0, 1, 3, 5, 7])
def test_a_dead_thruster_is_found_and_only_it(vehicle, j):
    found, det = drive(vehicle, 22.0, fail=(j, 10.0, "dead"))
    assert [k for _, k in found] == [j]
    assert 10.0 < found[0][0] < 10.0 + 6.0              # within 6 s (measured: 1.7-5.2 s)
    assert det.effectiveness[j] == 0.0 and det.health()[j] == 0.0
    assert np.all(np.delete(det.health(), j) == 1.0)


@pytest.mark.parametrize("j", [2, 4])
def test_a_stuck_thruster_is_found(vehicle, j):
    found, _ = drive(vehicle, 22.0, fail=(j, 10.0, "stuck"))
    assert [k for _, k in found] == [j]
    assert 10.0 < found[0][0] < 10.0 + 10.0             # measured 1.8-9.0 s


@pytest.mark.parametrize("alpha", [-0.5, 0.5])
def test_no_alarm_with_model_error(vehicle, alpha):
    # (7.1): the plant's M and D (1 + alpha) times the model's, the thesis's extremes
    found, det = drive(vehicle, 60.0, alpha=alpha, seed=1)
    assert found == []
    # the common gain error it learned is -alpha / (1 + alpha) (the exact residual of 7.1)
    assert det.gain_error == pytest.approx(-alpha / (1.0 + alpha), abs=0.05)


def test_no_alarm_with_biases(vehicle):
    T = vehicle.thrusters.T
    assert drive(vehicle, 60.0, bias=[3.0, -2.0, 1.0, 0.2, -0.2, 0.5], seed=2)[0] == []
    # a current that swings along thruster 7's own column: a push without command-following
    assert drive(vehicle, 60.0, bias_slow=list(3.0 * T[:, 7]), period=30.0, seed=3)[0] == []


def test_noise_no_false_alarm_and_still_finds_a_failure(vehicle):
    assert drive(vehicle, 180.0, noise=NOISE, seed=4)[0] == []       # 3 minutes
    found, _ = drive(vehicle, 22.0, fail=(0, 10.0, "dead"), noise=NOISE, seed=5)
    assert [k for _, k in found] == [0] and found[0][0] < 16.0


def test_an_idle_thruster_is_not_judged(vehicle):
    # not commanded: its failure does not show (nor matter)
    assert drive(vehicle, 25.0, fail=(3, 10.0, "dead"), idle=(3,))[0] == []


def test_reported_failures_are_not_judged_and_stamps_are_ordered(vehicle):
    det = FailureDetector(vehicle)
    assert det.update(0.0, np.zeros(6), np.zeros(6)) == []
    assert det.update(0.0, np.zeros(6), np.ones(6)) == []           # a repeat: ignored
    assert det.update(-1.0, np.zeros(6), np.ones(6)) == []          # older: ignored
    det.command(np.full(8, 10.0), health=np.array([1, 1, 1, 0, 1, 1, 1, 1.0]))
    # the thruster the allocator knows as failed is commanded but (by the allocator) 0 N; the
    # plant does not move: after a gap the window restarts, so nothing is concluded from it
    assert det.update(MAX_GAP_S + 0.1, np.zeros(6), np.zeros(6)) == []
    for k in range(1, 200):
        assert 3 not in det.update(MAX_GAP_S + 0.1 + k * DT, np.zeros(6), np.zeros(6))


@pytest.mark.parametrize("kwargs, match", [
    ({"threshold": 1.5}, r"detection_threshold: must be in \[0, 1\]"),
    ({"confirm_s": -1.0}, "detection_confirm_s"),
    ({"min_force": math.nan}, "detection_min_force_N"),
    ({"velocity_noise": (0.1,)}, "odometry_velocity_noise"),
    ({"velocity_noise": (0.1, -1.0)}, "odometry_velocity_noise"),
    ({"memory_s": 0.0}, "memory_s"),
    ({"threshold": True}, "detection_threshold"),
])
def test_bad_parameters(kwargs, match):
    with pytest.raises(DetectorError, match=match):
        DetectorParams(**kwargs)
    assert issubclass(DetectorError, ValueError)
