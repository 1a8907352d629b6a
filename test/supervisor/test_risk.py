"""The risk manager (vortex_supervisor/risk.py): the danger zone of sec. 5.2.2 against an
independent computation, and the Fig. 5.3 behaviour over time."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vortex_supervisor.risk import RiskError, RiskManager, RiskParams


def zone_oracle(eta, p, dist=2.0, half_deg=20.0):
    """Independent: the point in the body frame, then range and angle off +x."""
    c, s = math.cos(eta[5]), math.sin(eta[5])
    dx, dy, dz = p[0] - eta[0], p[1] - eta[1], p[2] - eta[2]
    bx, by = c * dx + s * dy, -s * dx + c * dy
    r = math.sqrt(dx * dx + dy * dy + dz * dz)
    return r <= dist and (r == 0 or math.degrees(abs(math.atan2(by, bx))) <= half_deg)


@pytest.mark.parametrize("psi", [0.0, 1.0, math.pi - 1e-3, -math.pi + 1e-3, -2.5])
def test_zone_matches_an_independent_computation(psi):
    rng = np.random.default_rng(7)
    eta = np.array([3.0, -2.0, 1.5, 0.0, 0.0, psi])
    pts = eta[:3] + rng.uniform(-3, 3, size=(400, 3)) * [1, 1, 0.3]
    rm = RiskManager()
    got = rm.in_zone(eta, pts)
    want = np.array([zone_oracle(eta, p) for p in pts])
    assert np.array_equal(got, want)
    assert got.any() and not got.all()


@pytest.mark.parametrize("r, deg, inside", [(1.99, 0.0, True), (2.01, 0.0, False),
                                            (1.5, 19.9, True), (1.5, 20.1, False),
                                            (1.5, 180.0, False), (1.5, -19.9, True)])
def test_zone_edges(r, deg, inside):
    eta = np.array([0.0, 0.0, 1.0, 0.0, 0.0, math.radians(170.0)])  # across the +-pi wrap
    a = math.radians(170.0 + deg)
    p = np.array([[r * math.cos(a), r * math.sin(a), 1.0]])
    assert RiskManager().in_zone(eta, p)[0] == inside


def test_a_ghost_does_not_stop_the_vehicle_an_obstacle_seen_4_of_6_frames_does():
    rm = RiskManager(RiskParams(distance_m=2.0, half_angle_deg=20.0, clear_s=3.0,
                                keep_clear_m=0.0))          # the thesis's rule alone
    eta = np.zeros(6)
    close, ghost = np.array([[1.8, 0.1, 0.0, 0.0]]), np.array([[0.6, 0.1, 0.0, 0.0]])
    empty = np.zeros((0, 4))
    assert not rm.step(0.0, eta, empty)
    assert not rm.step(0.1, eta, ghost)                     # one frame: a ghost, never a track
    for k in range(2, 12):
        assert not rm.step(0.1 * k, eta, empty)
    # a real obstacle: seen in frames 1, 2, 4, 5 of six (one missed) -> confirmed at the 4th hit
    handled = [rm.step(t, eta, f) for t, f in ((1.2, close), (1.3, close), (1.4, empty),
                                              (1.5, close), (1.6, close))]
    assert handled == [False, False, False, False, True]
    assert rm.closest == pytest.approx(math.hypot(1.8, 0.1), abs=0.05)


def test_risk_handling_ends_clear_s_after_the_obstacle_left_the_zone():
    rm = RiskManager(RiskParams(distance_m=2.0, half_angle_deg=20.0, clear_s=3.0,
                                keep_clear_m=0.0))
    t = np.arange(0.0, 20.0, 0.1)
    handled = crossing(rm, t)
    # the tracked obstacle left the zone (bearing beyond 20 deg) at y = 1.5 tan 20 deg
    left = (1.5 * math.tan(math.radians(20.0)) + 1.0) / 0.2
    end = t[len(handled) - 1 - np.argmax(handled[::-1])]
    assert handled.any() and not handled[-1]
    assert end == pytest.approx(left + 3.0, abs=0.45)


def crossing(rm, t):
    """An obstacle crossing 1.5 m ahead at 0.2 m/s (on the axis at t = 5 s), reported only while
    inside the front camera's +-20 deg; returns whether the risk was handled at each time."""
    out = []
    for tk in t:
        p = np.array([[1.5, -1.0 + 0.2 * tk, 0.0, 0.0]])
        seen = p if abs(math.atan2(p[0, 1], p[0, 0])) <= math.radians(20.0) else np.zeros((0, 4))
        out.append(rm.step(float(tk), np.zeros(6), seen))
    return np.array(out)


def test_an_obstacle_that_left_the_zone_sideways_is_carried_on_until_it_is_away():
    # It leaves the zone after ~2.7 s, but the vehicle waits until, carried on at its
    # velocity, it is 3 m away: sqrt(3^2 - 1.5^2) = 2.6 m to the side.
    t = np.arange(0.0, 30.0, 0.1)
    rm = RiskManager(RiskParams(clear_s=1.0, keep_clear_m=3.0))
    handled = crossing(rm, t)
    start = t[np.argmax(handled)]
    end = t[len(handled) - 1 - np.argmax(handled[::-1])]
    entered = 5.0 - 1.5 * math.tan(math.radians(20.0)) / 0.2
    assert entered < start <= entered + 0.45           # confirmed 4 frames after it came in
    assert math.hypot(1.5, -1.0 + 0.2 * end) > 3.0 - 0.05     # away before normal operation
    assert rm.tracks == []                                    # forgotten after memory_s
    early = RiskManager()
    crossing(early, np.arange(0.0, 7.0, 0.1))
    assert early.tracks[0].velocity == pytest.approx([0.0, 0.2], abs=0.02)   # filtered
    thesis = crossing(RiskManager(RiskParams(clear_s=1.0, keep_clear_m=0.0)), t)
    end_thesis = t[len(thesis) - 1 - np.argmax(thesis[::-1])]
    assert end_thesis < end - 5.0                            # the thesis's rule goes on sooner
    assert abs(-1.0 + 0.2 * end_thesis) < 1.5                # ... beside the obstacle


def test_bad_params():
    with pytest.raises(RiskError, match="distance_m"):
        RiskParams(distance_m=0.0)
    with pytest.raises(RiskError, match="half_angle_deg"):
        RiskParams(half_angle_deg=200.0)


def test_a_risk_manager_that_judged_nothing_for_a_while_starts_with_a_risk():
    """blackout_s: after a gap in the frames it judged (its process stopped), the first frame
    starts a risk handling, left as any other; a gap shorter than it does nothing."""
    from vortex_supervisor.risk import RiskManager, RiskParams
    rm = RiskManager(RiskParams(clear_s=1.0, blackout_s=2.0))
    eta = np.zeros(6)
    none = np.zeros((0, 4))
    for k in range(10):
        assert not rm.step(0.1 * k, eta, none)
    assert not rm.step(0.9 + 1.9, eta, none)           # 1.9 s: not a blackout
    assert rm.step(2.8 + 2.5, eta, none)               # 2.5 s: risk handling
    t = 5.3
    while rm.handling and t < 10.0:
        t += 0.1
        rm.step(t, eta, none)
    # clear_s after the first clear frame after it
    assert not rm.handling and t == pytest.approx(5.4 + 1.0, abs=0.15)
    off = RiskManager(RiskParams(blackout_s=0.0))
    off.step(0.0, eta, none)
    assert not off.step(100.0, eta, none)


def test_an_obstacle_that_stops_in_the_zone_ends_the_risk_and_becomes_an_object_to_avoid():
    """A diver swims into the zone and stops there (an ROV parked at the end of its run): the
    risk handling starts as for any obstacle; once the tracker has followed it still for
    STILL_AFTER_S it is an object paths keep clear of (WorldModel.blocking lists it) and the
    zone counts as clear, so the risk ends clear_s later instead of holding for ever. One that
    keeps moving in the zone keeps the risk."""
    from vortex_supervisor.world_model import STILL_AFTER_S
    eta = np.zeros(6)
    rm = RiskManager(RiskParams(clear_s=3.0))
    handled, t = [], 0.0
    for k in range(300):                         # 30 s at 10 Hz
        t = 0.1 * k
        x = max(3.0 - 0.3 * t, 1.5)              # from 3 m ahead at 0.3 m/s, stops at 1.5 m
        handled.append(rm.step(t, eta, np.array([[x, 0.0, 0.0, math.pi]])))
    stop_t = (3.0 - 1.5) / 0.3
    assert any(handled[:int(stop_t * 10) + 5])                  # a risk while it came
    assert not handled[-1]                                       # ... over once it stood still
    end = max(k for k, h in enumerate(handled) if h) * 0.1
    assert stop_t + STILL_AFTER_S <= end + 1e-9
    pts, rad, _ = rm.world.blocking()
    assert len(pts) == 1 and pts[0] == pytest.approx([1.5, 0.0], abs=0.1)
    # swimming laps across the zone 1.5 m ahead (0.15 m/s, the slowest generated obstacle,
    # turning every 3 m): never still, the risk holds
    rm = RiskManager(RiskParams(clear_s=3.0))
    for k in range(600):
        held = rm.step(0.1 * k, eta, np.array([[1.5, lap_y(0.1 * k, 0.15, 3.0), 0.0, 0.0]]))
        assert len(rm.world.blocking()[0]) == 0
    assert held


def lap_y(t, speed, length):
    """Across and back along y, centred on 0: a triangle wave [m]."""
    a = (t * speed) % (2.0 * length)
    return (a if a < length else 2.0 * length - a) - 0.5 * length


def noisy_frames(rng, x, y, sigma, miss):
    """One obstacle frame: the detection (x, y) with Gaussian noise sigma [m] per axis, or none
    with probability miss."""
    if rng.random() < miss:
        return np.zeros((0, 4))
    return np.array([[x + sigma * rng.normal(), y + sigma * rng.normal(), 0.0, 0.0]])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_still_obstacle_under_a_cameras_noise_is_still_and_a_slow_lap_is_not(seed):
    """Under noise like the harsh preset's at 2.5 m (0.25 m per axis, half the frames missed)
    the filter's speed estimate of a diver who stopped stays above STILL_MPS (the magnitude of
    a noisy velocity), so the old rule on it never called it still and the vehicle waited for
    it until its time ran out. The line fitted to its detections over STILL_WINDOW_S is slow:
    it stands still within STILL_MIN_SPAN_S + STILL_AFTER_S and a few seconds, and stays so;
    the risk ends. A lap at 0.15 m/s, 3 m ahead and turning every 3 m, at 0.15 m per axis and
    a fifth missed, is never still."""
    from vortex_supervisor.world_model import STILL_AFTER_S, STILL_MIN_SPAN_S, STILL_MPS
    rng = np.random.default_rng(seed)
    eta = np.zeros(6)
    rm = RiskManager(RiskParams(clear_s=3.0))
    still, held, fast = [], [], 0
    for k in range(400):                          # 40 s at 10 Hz, parked 1.8 m ahead
        held.append(rm.step(0.1 * k, eta, noisy_frames(rng, 1.8, 0.2, 0.25, 0.5)))
        trs = rm.world.confirmed("obstacle")
        still.append(any(rm.world.still(tr) for tr in trs))
        fast += any(math.hypot(tr.vx, tr.vy) >= STILL_MPS for tr in trs)
    assert fast > 100                              # the filter's speed: no help
    first = still.index(True) * 0.1
    assert STILL_MIN_SPAN_S + STILL_AFTER_S <= first <= STILL_MIN_SPAN_S + STILL_AFTER_S + 6.0
    assert all(still[still.index(True):])
    assert held[0] is False and any(held) and not held[-1]
    rm = RiskManager(RiskParams(clear_s=3.0))
    for k in range(900):                          # 90 s: six turns
        rm.step(0.1 * k, eta, noisy_frames(rng, 3.0, lap_y(0.1 * k, 0.15, 3.0), 0.15, 0.2))
        assert not any(rm.world.still(tr) for tr in rm.world.confirmed("obstacle"))
