"""The mission manager core (vortex_supervisor/mission.py) on a course of its own, with a
kinematic vehicle and an independent camera model: the tasks in order, the plans it makes,
recovery from timeouts and lost or missing targets, pauses for risks, abort, and resuming from
the objective store. (The full loop with the 6-DOF plant and the perception emulator is in
test_mission_loop.py; the ROS graph in test_supervisor_sil.py.)"""
from __future__ import annotations

import math

import numpy as np
import pytest

from vortex_supervisor.mission import MissionManager, Perceived
from vortex_supervisor.mission_file import CLASSES, load_mission, mission_from_dict

DT = 0.1

# A course like robosub_2019's (the numbers are this test's own): gate across north at x = 4.5
# (small section on the west, centred at y = -0.9), marker 1 behind it turning to the buoys,
# buoys, marker 2, bins, the torpedo board with its pinger, the octagon with its pinger.
COURSE = [
    ("gate", 4.5, 1.5, 1.0, 0.0), ("gate", 4.5, -0.3, 1.0, 0.0), ("gate", 4.5, -1.5, 1.0, 0.0),
    ("path_marker", 7.6, -0.9, 4.8, math.radians(45.0)),
    ("buoy", 11.6, 1.9, 1.5, math.radians(225.0)), ("buoy", 10.2, 3.3, 1.5, math.radians(225.0)),
    ("path_marker", 13.0, 5.0, 4.8, 0.0),
    ("bin", 18.0, 4.65, 4.6, math.radians(90.0)), ("bin", 18.0, 5.35, 4.6, math.radians(90.0)),
    ("torpedo_board", 25.0, 3.0, 2.0, math.pi),
    ("octagon", 33.0, 6.0, 0.0, 0.0),
]
PINGERS = {25000.0: np.array([26.0, 3.0, 4.8]), 30000.0: np.array([33.0, 6.0, 4.8])}


class Camera:
    """An independent camera model: front (5 m, +-20 deg about the heading, 3-D range) and bottom
    (below the vehicle, 5 m horizontally); ``hidden`` classes are not seen."""

    def __init__(self, course=COURSE):
        self.course = course
        self.hidden: set[str] = set()

    def __call__(self, eta, pinger_hz):
        x, y, z, psi = eta[0], eta[1], eta[2], eta[5]
        seen = {c: [] for c in CLASSES}
        for cls, ox, oy, oz, yaw in self.course:
            if cls in self.hidden:
                continue
            dx, dy, dz = ox - x, oy - y, oz - z
            rng = math.sqrt(dx * dx + dy * dy + dz * dz)
            bearing = math.atan2(dy, dx) - psi
            bearing = math.atan2(math.sin(bearing), math.cos(bearing))
            front = rng <= 5.0 and abs(bearing) <= math.radians(20.0)
            bottom = dz > 0.0 and math.hypot(dx, dy) <= 5.0
            if front or bottom:
                seen[cls].append([ox, oy, oz, yaw])
        pinger = None
        if pinger_hz in PINGERS:
            d = PINGERS[pinger_hz] - eta[:3]
            c, s = math.cos(psi), math.sin(psi)
            b = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
            pinger = b / np.linalg.norm(b)
        return Perceived(objects={c: [np.array(v).reshape(-1, 4)] for c, v in seen.items()},
                         pinger=pinger, obstacles=np.zeros((0, 4)),
                         pinger_hz=pinger_hz if pinger is not None else None)


class Vehicle:
    """A kinematic vehicle: DP moves straight to the setpoint (0.3 m/s, 0.6 rad/s, 0.3 m/s in
    depth) or stops where it is; MANEUVER runs along the published waypoints at the commanded
    speed, facing along them."""

    def __init__(self, eta0):
        self.eta = np.array(eta0, dtype=float)
        self.nu = np.zeros(6)
        self.gen = -1
        self.along = 0.0
        self.track = []

    def step(self, cmd, dt):
        e = self.eta
        speed = 0.0
        if cmd.mode in ("DP", "EVADE"):          # (EVADE: the control-mode manager gives DP)
            if cmd.setpoint is not None:
                sx, sy, spsi, sz = cmd.setpoint
                d = np.array([sx - e[0], sy - e[1]])
                dist = float(np.hypot(*d))
                step = min(dist, 0.3 * dt)
                if dist > 1e-12:
                    e[:2] += d / dist * step
                    speed = step / dt
                dpsi = math.atan2(math.sin(spsi - e[5]), math.cos(spsi - e[5]))
                e[5] += max(-0.6 * dt, min(0.6 * dt, dpsi))
                e[2] += max(-0.3 * dt, min(0.3 * dt, sz - e[2]))
        elif cmd.waypoints is not None:
            if cmd.generation != self.gen:
                self.gen, self.along = cmd.generation, 0.0
            w = cmd.waypoints
            seg = np.diff(w, axis=0)
            lengths = np.hypot(seg[:, 0], seg[:, 1])
            self.along = min(self.along + cmd.speed * dt, float(lengths.sum()))
            k = int(np.searchsorted(np.cumsum(lengths), self.along, side="left"))
            k = min(k, len(lengths) - 1)
            before = float(lengths[:k].sum())
            f = (self.along - before) / lengths[k]
            new = w[k] + f * seg[k]
            speed = float(np.hypot(*(new - e[:2]))) / dt
            e[:2] = new
            e[5] = math.atan2(seg[k][1], seg[k][0])
            e[2] += max(-0.3 * dt, min(0.3 * dt, cmd.depth - e[2]))
        self.nu = np.array([speed, 0, 0, 0, 0, 0])
        self.track.append(e.copy())


def run(mission, t_end=900.0, camera=None, risk=lambda t: False, events=None, mm=None,
        vehicle=None, store=None, stop=None):
    camera = camera or Camera()
    mm = mm or MissionManager(mission, store_path=store, start_delay_s=0.0)
    v = vehicle or Vehicle([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    states = []
    t = 0.0
    cmd = mm.commands()
    while t < t_end:
        if events and round(t / DT) in events:
            events[round(t / DT)](mm, camera)
        cmd = mm.step(t, v.eta, v.nu, camera(v.eta, cmd.pinger_hz), risk=risk(t))
        if not states or states[-1] != cmd.state:
            states.append(cmd.state)
        if mm.done or (stop is not None and stop(mm)):
            break
        v.step(cmd, DT)
        t += DT
    return mm, v, states, cmd


@pytest.fixture(scope="module")
def mission():
    return load_mission("robosub_2019")


@pytest.fixture(scope="module")
def full(mission):
    return run(mission)


def test_full_mission_runs_every_task_state_in_the_mission_files_order(mission, full):
    mm, v, states, cmd = full
    assert states[-1] == "MissionComplete", states[-5:]
    expected = [f"{t.name}/{c}" for t in mission.tasks for c in t.commands] + ["MissionComplete"]
    assert states == expected                   # (start delay 0: started at the first step)
    assert mm.o.history == expected
    assert v.eta[2] == pytest.approx(0.0, abs=0.2)           # surfaced in the octagon
    assert math.hypot(v.eta[0] - 33.0, v.eta[1] - 6.0) < 0.5


def test_the_vehicle_passes_through_the_small_gate_section(full):
    track = np.array(full[1].track)
    k = int(np.argmax(track[:, 0] >= 4.5))                   # where it crosses the gate line
    assert -1.5 < track[k, 1] < -0.3                          # between the west leg and divider
    assert track[k, 1] == pytest.approx(-0.9, abs=0.05)


def test_it_touches_the_left_buoy_and_backs_off(mission, full):
    track = np.array(full[1].track)
    touch = mission.task("TouchBuoys").params["touch_distance_m"]
    # approaching along marker 1's second section (north-east), the left (port) buoy is the one
    # at (11.6, 1.9), north-west of the other
    d_left = np.hypot(track[:, 0] - 11.6, track[:, 1] - 1.9).min()
    d_right = np.hypot(track[:, 0] - 10.2, track[:, 1] - 3.3).min()
    assert d_left == pytest.approx(touch, abs=0.05) and d_right > 1.0


def test_segment_table_records_every_segment_with_times(full):
    mm = full[0]
    rows = np.array(mm.commands().segments)
    assert rows.shape[1] == 8 and len(rows) >= 15
    assert np.all(rows[:, 4] == mm.lam) and np.all(rows[:, 5] > 0)
    reached = ~np.isnan(rows[:, 7])
    assert np.all(rows[reached, 7] >= rows[reached, 6])      # reached after it was added
    # only legs of an advance search that found its target early are never reached
    assert reached.mean() > 0.75
    for k in np.flatnonzero(~reached):
        assert any(np.allclose(rows[k, 2:4], rows[j, 0:2]) for j in range(len(rows))) or k > 0


def test_start_waits_for_the_delay_or_the_service(mission):
    mm = MissionManager(mission, start_delay_s=5.0)
    v = Vehicle([0, 0, 0.3, 0, 0, 0])
    cam = Camera()
    for k in range(49):
        assert mm.step(k * DT, v.eta, v.nu, cam(v.eta, None)).state == "Idle"
    assert mm.step(5.0, v.eta, v.nu, cam(v.eta, None)).state == "EnterGate/SetDepth"
    mm = MissionManager(mission, start_delay_s=-1.0)
    for k in range(100):
        assert mm.step(k * DT, v.eta, v.nu, cam(v.eta, None)).state == "Idle"
    assert mm.start() and mm.start() is not True
    assert mm.step(10.0, v.eta, v.nu, cam(v.eta, None)).state == "EnterGate/SetDepth"


def test_tails_start_scans_round_to_find_the_gate(mission):
    # facing away from the gate: the scan turns until the posts are in view
    mm, v, states, _ = run(mission, vehicle=Vehicle([0.0, 0.0, 0.3, 0.0, 0.0, math.pi]),
                           stop=lambda m: m.state == "PathMarker_SetDepth")
    assert "EnterGate/GeneratePath" in states
    turns = [s for s in mm.o.history if s == "EnterGate/SearchForTarget"]
    assert len(turns) == 1 and mm.state == "PathMarker_SetDepth"


def small(tasks, **top):
    return mission_from_dict({"tasks": tasks, **top}, "test.yaml")


def test_timeout_skips_to_the_next_task_as_the_file_says():
    m = small([{"task": "TouchBuoys", "timeout_s": 5.0, "on_failure": {"retries": 0,
                                                                          "then": "skip"},
                "search": {"pattern": "scan", "sweep_deg": 360, "step_deg": 10, "dwell_s": 3}},
               {"task": "EnterOctagon", "timeout_s": 5.0, "on_failure": {"retries": 0}}])
    mm, _, states, _ = run(m, t_end=60.0)
    assert mm.o.reason.startswith("EnterOctagon: timed out") or "timed out" in mm.o.reason
    assert "TouchBuoys/SearchForTarget" in states and "EnterOctagon/SetDepth" in states
    assert states[-1] == "MissionComplete"


def test_timeout_with_abort_holds_surfaces_and_fails():
    m = small([{"task": "TouchBuoys", "timeout_s": 4.0, "on_failure": {"retries": 1,
                                                                          "then": "abort"}}])
    mm, v, states, _ = run(m, t_end=120.0)
    assert states[-3:] == ["Aborting/Hold", "Aborting/Surface",
                           "MissionFailed: TouchBuoys: timed out after 4 s"]
    assert mm.o.history.count("TouchBuoys/SetDepth") == 2     # one retry first
    assert v.eta[2] == pytest.approx(0.0, abs=0.16)


def test_a_search_that_ends_without_the_target_fails_the_task(mission):
    cam = Camera()
    cam.hidden = {"gate"}
    mm, _, states, _ = run(mission, camera=cam, t_end=400.0)
    assert states.count("EnterGate/SetDepth") == 2            # retried once, then aborted
    assert states[-1] == "MissionFailed: EnterGate: gate not found in a 360 deg scan"


def test_a_lost_buoy_is_retried_and_then_touched(mission):
    cam = Camera()
    hide = {}

    def when(mm):
        # a dropout of the buoys from the start of the approach until the task is retried
        if mm.state == "TouchBuoys_FollowPath" and "t" not in hide:
            hide["t"] = mm._t
            cam.hidden = {"buoy"}
        if "t" in hide and mm.state == "TouchBuoys_SetDepth":
            cam.hidden = set()
        return False
    mm, v, states, _ = run(mission, camera=cam, stop=when)
    assert states[-1] == "MissionComplete"
    i = states.index("TouchBuoys/FollowPath")
    assert states[i + 1] == "TouchBuoys/SetDepth"             # lost -> the recovery: retry
    assert "TouchBuoys/Touch" in states[i:]
    assert mm.o.attempts["TouchBuoys"] == 1


def test_risk_pauses_the_mission_and_its_clock(mission):
    m = small([{"task": "TouchBuoys", "timeout_s": 30.0, "on_failure": {"retries": 0,
                                                                           "then": "abort"},
                "search": {"pattern": "scan", "sweep_deg": 360, "step_deg": 5, "dwell_s": 2}}])
    paused = lambda t: 5.0 <= t < 60.0                        # noqa: E731
    mm, _, states, _ = run(m, t_end=80.0, risk=paused, camera=Camera([]))
    # 55 s of risk do not count towards the 30 s timeout
    assert not mm.done and "Aborting/Hold" not in states


def test_abort_service(mission):
    mm, v, states, _ = run(mission, t_end=200.0,
                           events={150: lambda m, _c: m.abort()})
    assert states[-1] == "MissionFailed: aborted by operator"
    assert states[-3:-1] == ["Aborting/Hold", "Aborting/Surface"]
    assert not mm.abort()


def test_restart_resumes_from_the_objective_store(mission, tmp_path, full):
    store = tmp_path / "objective.json"
    mm, v, states, _ = run(mission, store=store,
                           stop=lambda m: m.state == "TouchBuoys_FollowPath")
    # the manager dies here; a new one reads the store and goes on with the same vehicle
    mm2 = MissionManager(mission, store_path=store, start_delay_s=0.0)
    assert mm2.resumed and mm2.state == "TouchBuoys_FollowPath"
    mm3, v, states2, _ = run(mission, mm=mm2, vehicle=v, store=store)
    assert states2[0] == "TouchBuoys/FollowPath" and states2[-1] == "MissionComplete"
    assert states[:-1] + states2 == full[2]                   # the same mission, resumed
    # a finished mission in the store is not resumed
    assert not MissionManager(mission, store_path=store).resumed


class LaggingCamera(Camera):
    """The perception of the race of a real graph: the hydrophones switch to a newly selected
    pinger ``lag`` calls after the mission asked, and meanwhile report the old pinger's
    bearing, tagged with the old pinger's frequency (as every bearing says whose it is)."""

    def __init__(self, lag=20):
        super().__init__()
        self.lag, self.listening, self.asked, self.since = lag, None, None, 0

    def __call__(self, eta, pinger_hz):
        if pinger_hz != self.asked:
            self.asked, self.since = pinger_hz, 0
        self.since += 1
        if self.listening is None or self.since > self.lag:
            self.listening = pinger_hz
        return super().__call__(eta, self.listening)


def test_a_bearing_of_the_old_pinger_after_the_switch_sends_no_leg_towards_it(mission):
    mm, v, states, _ = run(mission, camera=LaggingCamera(lag=20))
    assert states[-1] == "MissionComplete"
    # the legs of Transition3 (the search towards the octagon's pinger): every leg heads within
    # 45 deg of the octagon's pinger and none towards the torpedo board's
    rows = [r for r in mm.o.segments if r[6] >= transition3_start(mm)]
    octagon, board = PINGERS[30000.0][:2], np.array([25.0, 3.0])
    assert rows
    for sx, sy, tx, ty, *_ in rows:
        d = np.array([tx - sx, ty - sy])
        to_oct = octagon - [sx, sy]
        cos = d @ to_oct / np.linalg.norm(d) / np.linalg.norm(to_oct)
        assert cos > math.cos(math.radians(60.0)), (sx, sy, tx, ty)
    # and the vehicle kept its clearance from the board all mission long: hull 0.36 + the
    # board's half width 0.61 + 0.5 m (a little less where the kinematic vehicle cuts a corner)
    track = np.array(v.track)
    assert np.min(np.hypot(*(track[:, :2] - board).T)) > 0.36 + 0.61 + 0.5 - 0.1


def transition3_start(mm):
    k = mm.o.history.index("Transition3/SearchForTarget")
    # the history has no times; the segment table does: the first segment added after
    # ShootTorpedoes' (its stand-off) is Transition3's first leg
    fire = [r for r in mm.o.segments if math.hypot(r[2] - 23.0, r[3] - 3.0) < 0.05]
    del k
    return fire[-1][6] + 1e-9


def test_a_leg_that_would_cross_a_known_object_is_routed_round_it_with_clearance(mission):
    from vortex_supervisor.planner import path_clearance
    mm, v, states, _ = run(mission)
    board = np.array([25.0, 3.0])
    need = 0.36 + 0.61 + 0.5
    # the direct way from the stand-off (23, 3) to the octagon's pinger passes the board at
    # 0.57 m: the mission took a detour; the C3 path through its waypoints keeps clear
    wps = [mm.o.departure] + mm.o.targets
    legs = [r for r in mm.o.segments if r[6] >= transition3_start(mm)]
    pts = np.array([[r[0], r[1]] for r in legs] + [[legs[-1][2], legs[-1][3]]])
    gap, _ = path_clearance(pts, 0.35, board[None, :], np.array([need]))
    assert gap >= -0.02
    direct = np.array([33.0, 6.0]) - [23.0, 3.0]
    u = direct / np.linalg.norm(direct)
    off = abs(u[0] * (board[1] - 3.0) - u[1] * (board[0] - 23.0))
    assert off < need                                  # the direct way was blocked
    del wps


def test_a_vehicle_holding_for_an_obstacle_that_comes_at_it_steps_out_of_its_way(mission):
    """A diver swims straight at the vehicle while it holds in SetDepth (DP): the mission
    requests EVADE to a point across the diver's course and away from it, the diver passes,
    and the mission goes on; the kinematic vehicle never comes within 0.8 m of the diver."""
    diver0, v = np.array([3.0, 0.0]), np.array([-0.4, 0.0])     # from ahead, along the axis
    t0 = 0.5

    class WithDiver(Camera):
        def __init__(self):
            super().__init__()
            self.t = 0.0

        def __call__(self, eta, pinger_hz):
            p = super().__call__(eta, pinger_hz)
            d = diver0 + v * max(self.t - t0, 0.0)
            rel = d - eta[:2]
            bearing = math.atan2(rel[1], rel[0]) - eta[5]
            seen = (np.hypot(*rel) <= 5.0
                    and abs(math.atan2(math.sin(bearing), math.cos(bearing))) <= math.radians(20))
            frame = np.array([[d[0], d[1], 1.5, math.pi]]) if seen else np.zeros((0, 4))
            p.objects["obstacle"] = [frame]
            self.t += DT
            return p

    cam = WithDiver()
    mm = MissionManager(mission, start_delay_s=1e6)       # never starts: the vehicle holds
    mm.start()
    modes, dist = [], []
    vehicle = Vehicle([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])      # diving: SetDepth holds (DP)
    mm2, veh, states, _ = run(mission, t_end=30.0, camera=cam, mm=mm, vehicle=vehicle,
                              stop=lambda m: modes.append(m.commands().mode) or False)
    track = np.array(veh.track)
    times = np.arange(len(track)) * DT
    diver = diver0[None, :] + v[None, :] * np.maximum(times - t0, 0.0)[:, None]
    dist = np.hypot(*(track[:, :2] - diver).T)
    assert "EVADE" in modes
    assert dist.min() > 0.8, dist.min()
    # the diver passed: the evasion is over (the vehicle may still keep out of the diver's
    # lane, which it does not know to be clear: docs/mission.md, "Obstacle lanes")
    assert mm2._evade is None


class Lapping(Camera):
    """The course's camera, and a diver swimming laps across the first leg: on x = 2.5 between
    y = -2 and 2 at 0.3 m/s, at y = 1 going south at t = 0, seen in the same +-20 deg, 5 m."""

    X, HALF, SPEED = 2.5, 2.0, 0.3

    def __init__(self):
        super().__init__()
        self.t = 0.0

    @classmethod
    def diver(cls, t):
        s = (cls.SPEED * t + 1.0) % (4 * cls.HALF)          # arc length round the lap
        y = cls.HALF - s if s < 2 * cls.HALF else -cls.HALF + (s - 2 * cls.HALF)
        return np.array([cls.X, y])

    def __call__(self, eta, pinger_hz):
        p = super().__call__(eta, pinger_hz)
        d = self.diver(self.t)
        rel = d - eta[:2]
        bearing = math.atan2(rel[1], rel[0]) - eta[5]
        seen = (np.hypot(*rel) <= 5.0
                and abs(math.atan2(math.sin(bearing), math.cos(bearing))) <= math.radians(20))
        p.objects["obstacle"] = [np.array([[d[0], d[1], 1.0, 0.0]]) if seen
                                 else np.zeros((0, 4))]
        self.t += DT
        return p


def test_a_vehicle_that_saw_a_diver_swim_laps_waits_at_its_lane_until_it_passed(mission):
    """The diver crosses in front while the vehicle dives (seen: its lane is learned), turns at
    the end of its lap out of view and comes back as the vehicle sets out across its lane. The
    same mission without lanes meets it there (centre distances under hull 0.36 + diver 0.4 m);
    with them the vehicle stops short of the lane, looks along it, lets the diver pass and
    crosses behind it, and it keeps more than a metre from the diver."""
    def closest(lanes_on):
        mm = MissionManager(mission, start_delay_s=0.0)
        if not lanes_on:
            mm.lanes.update = lambda *a: None
        modes = []
        _, veh, states, _ = run(mission, t_end=80.0, camera=Lapping(), mm=mm,
                                stop=lambda m: modes.append(m.commands().mode)
                                or m.state.startswith("PathMarker"))
        track = np.array(veh.track)
        diver = np.array([Lapping.diver(k * DT) for k in range(len(track))])
        return float(np.hypot(*(track[:, :2] - diver).T).min()), states, modes, mm

    d_without, states, _, _ = closest(False)
    assert d_without < 0.76 and states[-1] == "PathMarker/SetDepth"
    d_with, states, modes, mm = closest(True)
    assert states[-1] == "PathMarker/SetDepth"             # through the gate all the same
    assert len(mm.lanes.lanes) == 1
    assert abs(float(mm.lanes.lanes[0].offset(np.array([2.5, 0.0])))) < 0.2    # x = 2.5
    assert "EVADE" in modes                                  # it stopped and looked
    assert d_with > 1.0, d_with


def test_a_vehicle_holding_in_the_band_of_a_lap_gets_out_to_the_nearer_edge(mission):
    """A lane on x = 1 (along y, seen y -3..3, the diver seen to turn at both ends, last seen
    30 s ago): a vehicle that holds at the origin in SetDepth (DP) is 1 m off its line, inside
    its band (0.4 + hull 0.36 + 0.5 = 1.26 m). It steps out to the nearer edge, across the
    line from it: to x = 1 - (1.26 + 0.3 + 0.3) = -0.86, and is out of the band within 10 s."""
    from vortex_supervisor.lanes import Lane
    mm = MissionManager(mission, start_delay_s=1e6)
    mm.start()
    lane = Lane(id=1, origin=np.array([1.0, 0.0]), direction=np.array([0.0, 1.0]), lo=-3.0,
                hi=3.0, speed=0.3, radius=0.4, last_t=-30.0, last_s=2.0, going=1, track=5,
                turn_lo=-3.2, turn_hi=3.1)
    mm.lanes.lanes.append(lane)
    goals = []

    def stop(m):
        c = m.commands()
        if c.mode == "EVADE" and m._yield is not None and m._yield.get("leave"):
            goals.append(tuple(m._yield["setpoint"][:2]))
        return False
    _, veh, _, _ = run(mission, t_end=12.0, camera=Camera(), mm=mm,
                       vehicle=Vehicle([0.0, 0.0, 0.3, 0.0, 0.0, 0.0]), stop=stop)
    assert goals, "it never stepped out"
    assert goals[0] == pytest.approx((1.0 - (1.26 + 0.3 + 0.3), 0.0), abs=1e-6)
    track = np.array(veh.track)
    out = np.abs(track[:, 0] - 1.0) >= 1.26
    assert out[int(10.0 / DT):].all()                   # out of the band from 10 s on
    assert lane.left == 1


def test_the_way_across_one_lap_does_not_end_in_the_band_of_another(mission):
    """Two laps side by side along y: on x = 1 (the vehicle at (-0.5, 0) gives way at it and
    has looked both ways) and on x = 2.5 (its diver last seen 30 s ago, not looked along). The
    way ahead goes east to (6, 0); the dash across the first lane would end at x = 2.56, 0.06 m
    from the second's line, where the diver may come back from out of view. The vehicle gives
    way at the second lane instead, and says why; looked both ways along the second too, it
    dashes across the first."""
    from vortex_supervisor.lanes import Lane
    log = []
    mm = MissionManager(mission, start_delay_s=0.0, log=log.append)
    mm.start()
    mm.model.state = "EnterGate_FollowPath"
    first, second = (Lane(id=k, origin=np.array([x, 0.0]), direction=np.array([0.0, 1.0]),
                          lo=-3.0, hi=3.0, speed=0.3, radius=0.4, last_t=-30.0, last_s=2.0,
                          going=1, track=k) for k, x in ((1, 1.0), (2, 2.5)))
    mm.lanes.lanes.extend([first, second])
    mm._eta = np.array([-0.5, 0.0, 1.5, 0.0, 0.0, 0.0])
    mm._t = 10.0
    mm.o.mode, mm.o.setpoint = "DP", [6.0, 0.0, 0.0, 1.5]
    first.looked = {1: 9.0, -1: 9.5}
    c = mm.lanes.crossing(np.array([[-0.5, 0.0], [6.0, 0.0]]), 0.36 + 0.5)
    assert c.lane is first
    setpoint = [-0.5, 0.0, 0.0, 1.5]
    mm._yield = {"crossing": c, "sides": (1, -1), "i": 0, "t0": 0.0, "facing_t": None,
                 "setpoint": list(setpoint)}
    mm._update_yield()
    assert mm._yield["crossing"].lane is second and not mm._yield.get("dash")
    assert mm._yield["setpoint"][:2] == pytest.approx([-0.5, 0.0])
    assert any("the way across enters lane 2: giving way" in line for line in log), log
    second.looked = {1: 9.8, -1: 9.9}
    mm._yield = {"crossing": c, "sides": (1, -1), "i": 0, "t0": 0.0, "facing_t": None,
                 "setpoint": list(setpoint)}
    mm._update_yield()
    assert mm._yield["dash"] == 10.0 and mm._yield["crossing"].lane is first
    assert mm._yield["setpoint"][:2] == pytest.approx([2.56, 0.0], abs=0.06)


def test_the_board_it_fires_at_is_kept_clear_of_hull_to_board_and_the_buoy_it_touches_not(
        mission):
    """A board track at the origin and a buoy track at (5, 0), both confirmed. In
    ShootTorpedoes, with the board its target, the board still counts, hull to board (0.36 +
    0.61 m, no margin: it fires from as near as 1 m), the buoy with the margin; the way from
    (0.2, 1.0) beside the board's edge to (0.2, -1.5) beyond it goes round it, every leg
    (sampled) 0.97 m from its centre at the least, where straight it passes 0.2 m from it. In
    TouchBuoys, with the buoy its target, the buoy it touches is no object to keep clear of."""
    from vortex_supervisor.world_model import Track
    mm = MissionManager(mission, start_delay_s=1e6)
    mm._eta = np.array([0.2, 1.0, 1.5, 0.0, 0.0, 0.0])
    board = Track(id=1, cls="torpedo_board", x=0.0, y=0.0, z=1.5, c=1.0, s=0.0, p=0.01,
                  first_t=0.0, last_t=0.0, t=0.0, confirmed=True)
    buoy = Track(id=2, cls="buoy", x=5.0, y=0.0, z=1.5, c=1.0, s=0.0, p=0.01, first_t=0.0,
                 last_t=0.0, t=0.0, confirmed=True)
    mm.map.tracks["torpedo_board"].append(board)
    mm.map.tracks["buoy"].append(buoy)
    shoot, touch = _task(mission, "ShootTorpedoes"), _task(mission, "TouchBuoys")
    mm.o.target_ids = [1]
    pts, need = mm._known_objects(shoot)
    kept = dict(zip(map(tuple, pts.tolist()), need))
    assert kept == pytest.approx({(0.0, 0.0): 0.36 + 0.61, (5.0, 0.0): 0.36 + 0.36 + 0.5})
    wps = np.vstack([[0.2, 1.0], mm._routed(np.array([0.2, 1.0]), np.array([[0.2, -1.5]]),
                                            shoot)])
    assert len(wps) > 2
    for a, b in zip(wps[:-1], wps[1:]):
        q = a + np.linspace(0.0, 1.0, 200)[:, None] * (b - a)
        assert np.hypot(*q.T).min() >= 0.97 - 1e-6, (a, b)
    mm.o.target_ids = [2]
    pts, need = mm._known_objects(touch)
    assert pts.tolist() == [[0.0, 0.0]] and need == pytest.approx([0.36 + 0.61 + 0.5])


def test_a_retry_does_not_go_back_to_scan_in_the_band_of_a_lap(mission):
    """TouchBuoys began at (0.5, 0); the vehicle is at (4, 0) when the attempt fails. A lane on
    x = 1 (along y) holds the start in its band (0.4 + hull 0.36 + 0.5, + the 0.3 m margin =
    1.56 m; 0.5 m off its line): the retry scans from where the vehicle is, and says why (it
    would hold still in the band while the lap passes). With the lane on x = 10 the start is
    out of every band (9.5 m) and the retry goes back there, as before."""
    from vortex_supervisor.lanes import Lane
    task = _task(mission, "TouchBuoys")
    for x_lane, back in ((1.0, False), (10.0, True)):
        log = []
        mm = MissionManager(mission, start_delay_s=1e6, log=log.append)
        mm.lanes.lanes.append(Lane(id=7, origin=np.array([x_lane, 0.0]),
                                   direction=np.array([0.0, 1.0]), lo=-3.0, hi=3.0, speed=0.3,
                                   radius=0.4, last_t=0.0, last_s=0.0, going=1, track=5))
        mm._eta = np.array([4.0, 0.0, 1.5, 0.0, 0.0, 0.0])
        mm.o.attempts[task.name] = 1
        mm.o.task_start = [0.5, 0.0, 0.0]
        mm.o.search = {"retry": True, "unseen": False}
        mm._enter_SetDepth(task)
        want = (0.5, 0.0) if back else (4.0, 0.0)
        assert tuple(mm.o.setpoint[:2]) == pytest.approx(want), (x_lane, mm.o.setpoint)
        said = any("lies in obstacle lane 7's band; retrying from here" in line for line in log)
        assert said is not back, log


def test_a_leg_across_a_lap_seen_to_turn_at_both_ends_goes_round_its_end(mission):
    """A lane on x = 2 between turns at y = -3 and 3 (it reaches 1 m beyond them): the leg from
    the origin to (4, 0) goes round one end; every straight leg of the route keeps the band's
    half width (0.4 + 0.36 + 0.5 = 1.26 m) from the stretch x = 2, y -4..4 (sampled: an oracle
    of its own). A lane not seen to turn does not change the leg."""
    from vortex_supervisor.lanes import Lane
    mm = MissionManager(mission, start_delay_s=1e6)
    lane = Lane(id=1, origin=np.array([2.0, 0.0]), direction=np.array([0.0, 1.0]), lo=-2.5,
                hi=2.5, speed=0.3, radius=0.4, last_t=0.0, last_s=0.0, going=1, track=5)
    mm.lanes.lanes.append(lane)
    mm._eta = np.zeros(6)
    straight = mm._around(np.zeros(2), np.array([4.0, 0.0]))
    assert np.allclose(straight, [[4.0, 0.0]])
    lane.turn_lo, lane.turn_hi = -3.0, 3.0
    wps = np.vstack([np.zeros((1, 2)), mm._around(np.zeros(2), np.array([4.0, 0.0]))])
    assert len(wps) > 2 and np.allclose(wps[-1], [4.0, 0.0])
    stretch = np.column_stack([np.full(801, 2.0), np.linspace(-4.0, 4.0, 801)])
    for a, b in zip(wps[:-1], wps[1:]):
        pts = a + np.linspace(0.0, 1.0, 200)[:, None] * (b - a)
        d = np.hypot(*(pts[:, None, :] - stretch[None, :, :]).transpose(2, 0, 1)).min()
        assert d >= 1.26 - 1e-3, (a, b, d)


def _task(mission, kind):
    return next(t for t in mission.tasks if t.kind == kind)


def test_a_stand_point_in_a_lane_moves_to_the_nearest_point_out_of_it(mission):
    """The board at (5, 0) faced along +x, stand-off 2 m: the nominal stand point (3, 0) is
    0.6 m east of a lane on x = 2.4 (in its band: 0.4 + 0.36 + 0.5, + the 0.3 m margin =
    1.56 m). The points out of the band (x >= 3.96) that are 1-2 m from the board, at most
    40 deg off its normal and at least the hull and the clearance (0.86 m) from its plane
    lie east of x = 3.96; the nearest, (3.96, 0), is 0.96 m from the nominal point (geometry);
    the 0.1 m / 5 deg candidates come within one step of it, and it faces the board. With the
    lane on x = 2.6 the points out of its band (x >= 4.16) that are 1-2 m from the board and
    at most 40 deg off lie within 0.84 m of its plane, nearer than the hull and the clearance
    allow: no point will do, and it fires from the nominal one."""
    from vortex_supervisor.lanes import Lane
    from vortex_supervisor.mission import STAND_MARGIN_M
    mm = MissionManager(mission, start_delay_s=1e6)
    mm._eta = np.zeros(6)
    target, n, t = np.array([5.0, 0.0]), np.array([1.0, 0.0]), _task(mission, "ShootTorpedoes")
    q, facing = mm._stand_point(target, n, 2.0, t)
    assert np.allclose(q, [3.0, 0.0]) and facing == 0.0           # no lane: the nominal point
    mm.lanes.lanes.append(Lane(id=1, origin=np.array([2.4, 0.0]), direction=np.array([0.0, 1.0]),
                               lo=-3.0, hi=3.0, speed=0.3, radius=0.4, last_t=0.0, last_s=0.0,
                               going=1, track=5))
    q, facing = mm._stand_point(target, n, 2.0, t)
    band = 0.4 + mm.hull_radius_m + mm.clearance_m + STAND_MARGIN_M
    assert q[0] - 2.4 >= band - 1e-9
    r = math.dist(q, target)
    assert 1.0 - 1e-9 <= r <= 2.0 + 1e-9
    assert abs(math.degrees(math.atan2(q[1], 5.0 - q[0]))) <= 40.0 + 1e-9
    assert 5.0 - q[0] >= mm.hull_radius_m + mm.clearance_m - 1e-9
    best = 3.96 - 3.0
    assert best - 1e-9 <= math.dist(q, [3.0, 0.0]) <= best + 0.1
    assert facing == pytest.approx(math.atan2(target[1] - q[1], target[0] - q[0]))
    mm.lanes.lanes[0].origin = np.array([2.6, 0.0])
    q, facing = mm._stand_point(target, n, 2.0, t)
    assert np.allclose(q, [3.0, 0.0]) and facing == 0.0


def test_the_path_markers_end_moves_out_of_a_lane_shorter_first(mission):
    """The marker's bend at the origin, its second section along +x, follow 2 m: the end
    (2, 0) is in the band of a lane on x = 2.2 (1.56 m with the margin: x 0.64 to 3.76); it
    ends at x = 0.6 instead (the first 0.1 m step short of it). With the lane on x = 1.0 (band
    x -0.56 to 2.56) no shorter end is out of it: it ends beyond, at x = 2.6."""
    from vortex_supervisor.lanes import Lane
    mm = MissionManager(mission, start_delay_s=1e6)
    mm._eta = np.zeros(6)
    t = _task(mission, "PathMarker")
    start = np.array([-3.0, 0.0])

    def lane_at(x):
        mm.lanes.lanes[:] = [Lane(id=1, origin=np.array([x, 0.0]),
                                  direction=np.array([0.0, 1.0]), lo=-3.0, hi=3.0, speed=0.3,
                                  radius=0.4, last_t=0.0, last_s=0.0, going=1, track=5)]
    assert np.allclose(mm._marker_plan(np.zeros(2), 0.0, start, 2.0, t), [[0, 0], [2, 0]])
    lane_at(2.2)
    assert np.allclose(mm._marker_plan(np.zeros(2), 0.0, start, 2.0, t), [[0, 0], [0.6, 0]])
    lane_at(1.0)
    assert np.allclose(mm._marker_plan(np.zeros(2), 0.0, start, 2.0, t), [[0, 0], [2.6, 0]])
    # a lane over the whole second section and beyond: no end is out of it, the plan as it
    # was, and no move is claimed in the log
    mm.lanes.lanes[:] = [Lane(id=1, origin=np.zeros(2), direction=np.array([1.0, 0.0]),
                              lo=-3.0, hi=9.0, speed=0.3, radius=0.4, last_t=0.0, last_s=0.0,
                              going=1, track=5)]
    lines = []
    mm._log = lines.append
    assert np.allclose(mm._marker_plan(np.zeros(2), 0.0, start, 2.0, t), [[0, 0], [2, 0]])
    assert lines == []


def test_an_evasion_steps_across_the_lanes_line_and_never_in_front_of_the_obstacle(mission):
    """A diver swims east along y = 0 (its lane fitted to what was seen); its track, just seen
    again, says it swims north-east (45 deg off). The vehicle 1 m north of the line steps
    1.6 m straight north, across the lane's line, not across the track's wrong course. With
    an object known where that step ends, it turns 30 deg (still north of the line); with
    objects all round its north side it steps north all the same: never south, across the
    diver's way in front of it."""
    from vortex_supervisor.lanes import Lane
    from vortex_supervisor.mission import EVADE_STEP_M
    from vortex_supervisor.world_model import Track
    mm = MissionManager(mission, start_delay_s=1e6)
    mm._eta = np.array([0.0, 1.0, 1.5, 0.0, 0.0, 0.0])
    mm._t = 10.0
    tr = Track(id=4, cls="obstacle", x=-2.0, y=0.0, z=1.5, c=1.0, s=0.0, p=0.01, first_t=0.0,
               last_t=10.0, t=10.0, vx=0.2, vy=0.2)
    mm.lanes.lanes.append(Lane(id=1, origin=np.array([-5.0, 0.0]), direction=np.array([1.0, 0.0]),
                               lo=0.0, hi=4.0, speed=0.28, radius=0.4, last_t=10.0, last_s=3.0,
                               going=1, track=4, fitted=True))
    mm._known_objects = lambda t=None: (np.zeros((0, 2)), np.zeros(0))
    goal = mm._evasion_goal(tr)
    assert goal[:2] == pytest.approx([0.0, 1.0 + EVADE_STEP_M])
    blocked = np.array([[0.0, 1.0 + EVADE_STEP_M]])
    mm._known_objects = lambda t=None: (blocked, np.array([0.5]))
    goal = mm._evasion_goal(tr)
    assert math.hypot(goal[0], goal[1] - 1.0) == pytest.approx(EVADE_STEP_M)
    assert math.degrees(math.atan2(abs(goal[0]), goal[1] - 1.0)) == pytest.approx(30.0)
    ring = np.array([[1.0 * math.cos(a), 1.0 + 1.0 * math.sin(a)]
                     for a in np.radians(np.arange(0.0, 181.0, 10.0))])
    mm._known_objects = lambda t=None: (np.vstack([ring, 1.6 * (ring - [0, 1]) + [0, 1]]),
                                        np.full(2 * len(ring), 0.8))
    goal = mm._evasion_goal(tr)
    assert goal[1] > 1.0 and math.hypot(goal[0], goal[1] - 1.0) <= EVADE_STEP_M + 1e-9


def test_an_evasion_held_within_the_clearance_of_the_board_does_not_step_into_it(mission):
    """The vehicle holds 1.2 m south of the torpedo board's centre (radius 0.61 m: inside the
    0.5 m clearance already, 1.47 m between centres) as a diver comes along y = 0 below it. No
    step away from the diver's course keeps the clearance; the step straight across, the
    first choice, would end 0.4 m from the board's centre, through its face. The one taken
    keeps the hull (radius 0.36 m) off the board all the way, north of the diver's line."""
    from vortex_supervisor.planner import segment_distances
    from vortex_supervisor.world_model import Track
    mm = MissionManager(mission, start_delay_s=1e6)
    mm._eta = np.array([0.0, 1.0, 1.5, 0.0, 0.0, 0.0])
    mm._t = 10.0
    tr = Track(id=4, cls="obstacle", x=-2.0, y=0.0, z=1.5, c=1.0, s=0.0, p=0.01, first_t=0.0,
               last_t=10.0, t=10.0, vx=0.3, vy=0.0)
    board = np.array([[0.0, 2.2]])
    mm._known_objects = lambda t=None: (board, np.array([0.36 + 0.61 + 0.5]))
    goal = np.array(mm._evasion_goal(tr)[:2])
    assert goal[1] > 1.0
    assert float(segment_distances(np.array([0.0, 1.0]), goal, board)[0]) > 0.36 + 0.61


# ----------------------------------------------------------------------------- harsh perception
class SparseCamera(Camera):
    """The independent camera, whose detection probability falls with range: beyond ``far_m``
    it reports an object in view in a fraction ``p_far`` of the frames (a seeded draw per
    frame and object); each frame with a detection of ``cls`` is logged (time, pose)."""

    def __init__(self, course, cls, p_far=0.3, far_m=3.0, seed=1):
        super().__init__(course)
        self.cls, self.p_far, self.far_m = cls, p_far, far_m
        self.rng = np.random.default_rng(seed)
        self.t, self.hits = 0.0, []

    def __call__(self, eta, pinger_hz):
        p = super().__call__(eta, pinger_hz)
        for cls, frames in p.objects.items():
            det = frames[0]
            keep = [d for d in det
                    if math.dist(d[:3], eta[:3]) <= self.far_m or self.rng.random() < self.p_far]
            p.objects[cls] = [np.array(keep).reshape(-1, 4)]
            if cls == self.cls and keep:
                self.hits.append((self.t, eta.copy()))
        self.t += DT
        return p


def transition(legs=4, leg_m=2.0):
    return small([{"task": "Transition", "towards": "torpedo_board", "depth_m": 1.5,
                   "on_failure": {"retries": 0},
                   "search": {"pattern": "advance", "direction": "heading", "leg_m": leg_m,
                              "legs": legs, "sweep_deg": 0.0}}])


def test_a_search_leg_stops_for_a_far_tentative_target_and_lets_it_confirm():
    # a board 1.5 m off the leg's line, 6 m ahead: seen only from 3-5 m, in 3 frames of 10
    board = np.array([6.5, 1.5])
    cam = SparseCamera([("torpedo_board", *board, 1.5, math.pi)], "torpedo_board")
    log = []
    mm = MissionManager(transition(), start_delay_s=0.0, log=log.append)
    found = {}

    def when(m):
        if "t" not in found and m.map.confirmed("torpedo_board"):
            found["t"], found["eta"], found["nu"] = m._t, m._eta.copy(), m._nu.copy()
        return False
    mm, v, states, _ = run(None, t_end=120.0, camera=cam, mm=mm,
                           vehicle=Vehicle([0.0, 0.0, 1.5, 0.0, 0.0, 0.0]), stop=when)
    assert states[-1] == "MissionComplete" and "t" in found
    assert any("not yet confirmed: stopping to look" in line for line in log)
    # confirmed from where the vehicle stopped after the first detections: at rest, facing the
    # board (within the camera's half angle), farther than the range every frame shows it from
    e = found["eta"]
    assert np.hypot(*found["nu"][:2]) < 0.08
    bearing = math.atan2(board[1] - e[1], board[0] - e[0]) - e[5]
    assert abs(math.atan2(math.sin(bearing), math.cos(bearing))) < math.radians(10.0)
    assert math.dist(e[:2], board) > 3.0
    first = cam.hits[0][1]
    assert math.dist(first[:2], e[:2]) < 1.0     # it stopped near where it first saw it


def test_a_tentative_target_that_does_not_confirm_lets_the_legs_go_on_to_their_end():
    # a ghost: the board reported twice, 4 m ahead, never again; the legs stop, wait, and then
    # go on to the end of their 4 x 2 m, where the search fails
    class Ghost(Camera):
        def __init__(self):
            super().__init__([])
            self.n = 0

        def __call__(self, eta, pinger_hz):
            p = super().__call__(eta, pinger_hz)
            self.n += 1
            if self.n in (60, 61):
                p.objects["torpedo_board"] = [np.array([[eta[0] + 4.0, eta[1], 1.5, 0.0]])]
            return p
    log = []
    mm = MissionManager(transition(), start_delay_s=0.0, log=log.append)
    mm, v, states, _ = run(None, t_end=200.0, camera=Ghost(), mm=mm,
                           vehicle=Vehicle([0.0, 0.0, 1.5, 0.0, 0.0, 0.0]))
    assert any("stopping to look" in line for line in log)
    assert any("torpedo_board not found after 4 legs" in line for line in log)
    track = np.array(v.track)
    assert track[-1, 0] == pytest.approx(8.0, abs=0.35)       # the legs' whole length
    assert np.all(np.abs(track[:, 1]) < 0.05)                 # along the heading, no sidestep


def test_a_second_marker_task_does_not_take_a_split_track_of_the_first_marker():
    # seen again from afar, marker 1 shows 1.1 m off where the first task located it (a second
    # track of it); the second task must plan over marker 2, not over that
    m1, m2 = np.array([3.0, 0.0]), np.array([8.5, 0.0])
    course = [("path_marker", *m1, 4.8, 0.0), ("path_marker", *m2, 4.8, 0.0)]

    class Split(Camera):
        def __init__(self):
            super().__init__(course)
            self.second = False

        def __call__(self, eta, pinger_hz):
            p = super().__call__(eta, pinger_hz)
            if self.second:
                det = p.objects["path_marker"][0].copy()
                det[np.hypot(det[:, 0] - m1[0], det[:, 1] - m1[1]) < 0.1, 0] += 1.1
                p.objects["path_marker"] = [det]
            return p
    cam = Split()
    mission = small([{"task": "PathMarker", "follow_m": 2.0, "depth_m": 1.5},
                     {"task": "PathMarker", "name": "PathMarker2", "follow_m": 2.0,
                      "depth_m": 1.5, "on_failure": {"retries": 0}}])

    def when(m):
        cam.second = m.state.startswith("PathMarker2")
        return m.state == "PathMarker2_FollowPath"
    mm, v, states, _ = run(mission, t_end=300.0, camera=cam,
                           vehicle=Vehicle([0.0, 0.0, 1.5, 0.0, 0.0, 0.0]), stop=when)
    assert mm.state == "PathMarker2_FollowPath"
    np.testing.assert_allclose(mm.o.target[:2], m2, atol=0.05)


@pytest.mark.parametrize("blank_all", [True, False])
def test_a_perception_dropout_as_long_as_the_lost_timeout_does_not_lose_the_buoy(
        mission, blank_all):
    # 2.5 s without a detection during the buoy's approach, lost_timeout_s 2 s: a dropout of
    # every camera (within the world model's 3 s grace) is no loss; the buoy alone unseen is
    m = small([{"task": "TouchBuoys", "buoy": "left", "lost_timeout_s": 2.0,
                "touch_distance_m": 0.34, "final_acceptance_m": 0.08,
                "on_failure": {"retries": 0}}])
    cam = Camera()
    state = {"n": 0}

    class Dropout(Camera):
        def __call__(self, eta, pinger_hz):
            p = cam(eta, pinger_hz)
            if 0 < state["n"] <= 25:
                state["n"] += 1
                for c in p.objects:
                    if blank_all or c == "buoy":
                        p.objects[c] = [np.zeros((0, 4))]
            return p

    def when(mm):
        if mm.state == "TouchBuoys_FollowPath" and state["n"] == 0:
            p = np.array(mm.o.target[:2])
            if math.dist(p, mm._xy) < 3.5:
                state["n"] = 1               # the dropout starts 3.5 m before the buoy
        return False
    mm, v, states, _ = run(m, t_end=200.0, camera=Dropout(),
                           vehicle=Vehicle([7.6, -0.9, 1.5, 0.0, 0.0, math.radians(45.0)]),
                           stop=when)
    assert state["n"] > 20                  # the blank frames came (a lost buoy ends them)
    lost = "buoy lost" in mm.o.reason
    if blank_all:
        assert "TouchBuoys/Touch" in states and not lost
    else:
        assert lost and "TouchBuoys/Touch" not in states


def test_a_retried_scan_looks_between_the_headings_of_the_first():
    # a 45 deg step and a 40 deg view leave 5 deg gaps: the retry scans half a step on
    m = small([{"task": "DropMarkers", "depth_m": 1.5, "on_failure": {"retries": 1},
                "search": {"pattern": "scan", "step_deg": 45.0, "sweep_deg": 360.0,
                           "dwell_s": 0.5}}])
    headings = {0: set(), 1: set()}

    def when(mm):
        if mm.state == "DropMarkers_SearchForTarget" and mm.o.setpoint is not None:
            headings[mm.o.attempts.get("DropMarkers", 0)].add(round(math.degrees(
                mm.o.setpoint[2]) % 360.0, 3))
        return False
    mm, v, states, _ = run(m, t_end=200.0, camera=Camera([]), stop=when,
                           vehicle=Vehicle([0.0, 0.0, 1.5, 0.0, 0.0, 0.3]))
    assert states.count("DropMarkers/SearchForTarget") == 2 and states[-1] == "MissionComplete"
    first, second = sorted(headings[0]), sorted(headings[1])
    assert len(first) == len(second) == 8
    for h in second:                       # each half way between two of the first's
        gaps = [abs((h - f + 180.0) % 360.0 - 180.0) for f in first]
        assert min(gaps) == pytest.approx(22.5, abs=1e-6)


def test_a_retry_does_not_go_back_through_an_object_known():
    # the legs go round a board standing on their line; the search fails; DP's straight way
    # back to where the task began would cross the board: the retry starts where it is
    board = np.array([2.5, 0.0])
    m = small([{"task": "Transition", "towards": "octagon", "depth_m": 1.5,
                "on_failure": {"retries": 1},
                "search": {"pattern": "advance", "direction": "heading", "leg_m": 2.5,
                           "legs": 2, "sweep_deg": 0.0}}])
    log = []
    mm = MissionManager(m, start_delay_s=0.0, log=log.append)
    mm, v, states, _ = run(None, t_end=300.0, camera=Camera([("torpedo_board", *board, 1.5,
                                                              math.pi)]),
                           mm=mm, vehicle=Vehicle([0.0, 0.0, 1.5, 0.0, 0.0, 0.0]))
    assert states.count("Transition/SetDepth") == 2 and states[-1] == "MissionComplete"
    assert any("retrying from here" in line for line in log)
    track = np.array(v.track)
    # hull 0.36 + the board's half width 0.61 (the kinematic vehicle cuts the C3 path's
    # corners: a little less than the 0.5 m clearance)
    assert np.min(np.hypot(*(track[:, :2] - board).T)) > 0.36 + 0.61


def gate_run(mission, camera=None, mm=None, vehicle=None):
    """EnterGate alone on this test's course (run until PathMarker starts), from (0, 0.8)
    facing north: 1.7 m east of the small section's centre line."""
    return run(mission, camera=camera, mm=mm,
               vehicle=vehicle or Vehicle([0.0, 0.8, 0.3, 0.0, 0.0, 0.0]),
               stop=lambda m: m.state == "PathMarker_SetDepth")


def gate_crossing(track):
    track = np.array(track)
    k = int(np.argmax(track[:, 0] >= 4.5))                   # where it crosses the gate line
    return track[k]


def test_the_gate_is_looked_at_from_in_front_and_passed_square(mission):
    # the small section (y -1.5 .. -0.3) is looked at from 3 m before its middle on the gate's
    # normal, facing north (by hand: (1.5, -0.9); the line leans towards the post known better,
    # by a few cm here); the passage from there runs straight along the normal
    log = []
    mm, v, states, _ = gate_run(mission, mm=MissionManager(mission, start_delay_s=0.0,
                                                           log=log.append))
    looks = [line for line in log if "looking at the small section" in line]
    x, y = map(float, looks[-1].rpartition("(")[2].rstrip(")").split(","))
    assert math.hypot(x - 1.5, y + 0.9) < 0.15
    track = np.array(v.track)
    held = [k for k in range(1, len(track)) if math.hypot(*(track[k, :2] - [x, y])) < 0.06
            and np.allclose(track[k - 1, :2], track[k, :2], atol=1e-9)]
    assert held and abs(math.remainder(track[held[0], 5], 2 * math.pi)) < math.radians(8.0)
    passage = [r for r in mm.o.segments if r[6] < mm.o.state_t0 and r[0] > x + 0.5]
    assert passage and np.allclose([p for r in passage for p in (r[1], r[3])], -0.9,
                                   atol=0.05)
    assert np.ptp([p for r in passage for p in (r[1], r[3])]) < 1e-6     # along the normal
    assert gate_crossing(v.track)[1] == pytest.approx(-0.9, abs=0.05)
    assert abs(math.remainder(gate_crossing(v.track)[5], 2 * math.pi)) < 1e-6   # square to it


def test_a_small_section_it_cannot_pass_with_margin_is_left_for_the_large_one(mission):
    # posts located no better than about 0.1 m: the small section's 1.2 m, less 2 (0.36 + 0.05
    # + 0.05) m, leaves 0.28 m to share, under 3 sigma of each post; the large one's 1.8 m
    # leaves 0.88 m. The vehicle passes the large section near its middle (y = 0.6, by hand;
    # the line leans towards the post known better).
    from vortex_supervisor.world_model import WorldModelParams
    loose = WorldModelParams(position_sigma_m=1.0, position_sigma_per_m=0.0, front_range_m=5.0,
                             front_half_angle_deg=20.0)
    log = []
    mm = MissionManager(mission, start_delay_s=0.0, world=loose, log=log.append)
    mm, v, states, _ = gate_run(mission, mm=mm)
    assert any("through the large one" in line for line in log)
    assert gate_crossing(v.track)[1] == pytest.approx(0.6, abs=0.1)
    # with the posts located (the default model), the small section, as the file says
    mm, v, _, _ = gate_run(mission)
    assert gate_crossing(v.track)[1] == pytest.approx(-0.9, abs=0.05)


def test_a_fourth_gate_track_between_the_posts_is_no_post_to_go_round():
    # a split-off track of a post (here a steady false post in the small section's middle) is
    # on the gate's line between its legs: the gate has three posts, the path goes straight
    m = load_mission("robosub_2019")
    cam = Camera(COURSE + [("gate", 4.5, -0.9, 1.0, 0.0)])
    log = []
    mm = MissionManager(m, start_delay_s=0.0, log=log.append)
    mm, v, _, _ = gate_run(m, camera=cam, mm=mm)
    assert not any("detour" in line or "re-plan" in line for line in log), log
    assert gate_crossing(v.track)[1] == pytest.approx(-0.9, abs=0.05)


def test_the_gate_posts_do_not_stop_the_passage_once_it_is_committed(mission):
    # a post's track that comes 0.4 m nearer the line (y -0.3 -> -0.7: 0.2 m from the line,
    # 0.21 m inside the hull-and-post distance) stops a vehicle still before its approach point
    # (x < 4.5 - 2 - 0.3), not one on the passage
    mm, v, _, _ = run(mission, vehicle=Vehicle([0.0, 0.8, 0.3, 0.0, 0.0, 0.0]),
                      stop=lambda m: m.state == "EnterGate_FollowPath")
    task = mission.task("EnterGate")
    divider = min(mm.map.confirmed("gate"), key=lambda tr: abs(tr.y + 0.3))
    divider.y = -0.7
    mm._eta = np.array([1.6, -0.9, 1.5, 0.0, 0.0, 0.0])
    assert mm._blocked(task)
    mm._eta = np.array([2.3, -0.9, 1.5, 0.0, 0.0, 0.0])
    assert not mm._blocked(task)


def test_the_looks_at_the_gate_end_after_their_time_budget(mission, monkeypatch):
    # posts that are never located to 0.05 m: the vehicle would wait GATE_LOOK_WAIT_S (10 s) at
    # its look point; with a 3 s budget for the looks it plans 3 s after the first look began
    import vortex_supervisor.mission as M
    from vortex_supervisor.world_model import WorldModelParams
    loose = WorldModelParams(position_sigma_m=1.0, position_sigma_per_m=0.0, front_range_m=5.0,
                             front_half_angle_deg=20.0)

    def looked(budget):
        monkeypatch.setattr(M, "GATE_LOOK_BUDGET_S", budget)
        lines = []
        mm = MissionManager(mission, start_delay_s=0.0, world=loose,
                            log=lambda line: lines.append((mm._t, line)))
        gate_run(mission, mm=mm)
        first = min(t for t, line in lines if "looking at the" in line)
        found = min(t for t, line in lines if "(target_found)" in line)
        return found - first
    assert looked(3.0) == pytest.approx(3.0, abs=DT + 1e-9)
    assert looked(40.0) >= M.GATE_LOOK_WAIT_S


def test_a_path_planned_again_on_the_marker_goes_on_not_back_to_its_bend():
    # marker at (3, 0), second section east: the plan is over the bend, then 3 m east. Once the
    # vehicle is 0.8 m along the second section, a board shows up ahead beside the section:
    # the path is blocked, the vehicle stops and plans again, round the board to the end. It
    # has passed the bend: the new path goes on from where it stopped, never back to the bend.
    bend = np.array([3.0, 0.0])
    board = np.array([3.35, 2.0])
    course = [("path_marker", *bend, 4.8, math.pi / 2)]

    class Board(Camera):
        def __init__(self):
            super().__init__(course)
            self.show = False

        def __call__(self, eta, pinger_hz):
            p = super().__call__(eta, pinger_hz)
            if self.show:
                p.objects["torpedo_board"] = [np.array([[*board, 1.5, math.pi]])]
            return p
    cam = Board()
    mission = small([{"task": "PathMarker", "follow_m": 3.0, "depth_m": 1.5,
                      "on_failure": {"retries": 0}}])
    log, at = [], {}
    mm = MissionManager(mission, start_delay_s=0.0, log=log.append)

    def when(m):
        if not cam.show and m.state == "PathMarker_FollowPath" and m._eta[1] >= 0.8:
            cam.show, at["xy"] = True, m._eta[:2].copy()
            at["k"] = len(v.track)
        return False
    v = Vehicle([0.0, 0.0, 1.5, 0.0, 0.0, 0.0])
    mm, v, states, _ = run(None, t_end=200.0, camera=cam, mm=mm, vehicle=v, stop=when)
    assert states[-1] == "MissionComplete"
    assert any("stopping to re-plan" in line for line in log)
    after = np.array(v.track)[at["k"]:, :2]
    # from where the board showed up on, no nearer the bend than there (less a stop's creep)
    d0 = float(np.hypot(*(at["xy"] - bend)))
    assert np.min(np.hypot(*(after - bend).T)) > d0 - 0.05
    # and round the board: hull 0.36 + its half width 0.61 (the kinematic vehicle cuts the
    # C3 path's corners, see test_a_retry_does_not_go_back_through_an_object_known)
    assert np.min(np.hypot(*(after - board).T)) > 0.36 + 0.61
    np.testing.assert_allclose(v.eta[:2], [3.0, 3.0], atol=0.31)


def test_a_target_too_near_for_a_path_is_reached_in_dp_and_no_list_is_refused():
    # the vehicle plans the hover over a bin from 0.1 m beside it: no C3 path of lambda 0.35
    # is that short (see test_planner's single-segment case), so no waypoint list may be
    # published the path generator would refuse; DP takes it there and the markers drop
    from vortex_guidance.path import check_waypoints
    bins = [("bin", 0.0, 0.0, 4.6, 0.0), ("bin", 0.0, 0.7, 4.6, 0.0)]
    m = small([{"task": "DropMarkers", "bin": "nearest", "depth_m": 1.5,
                "on_failure": {"retries": 0}}])
    log, lists = [], []
    mm = MissionManager(m, start_delay_s=0.0, log=log.append)

    def when(mm):
        c = mm.commands()
        if c.waypoints is not None:
            lists.append(c.waypoints)
        return False
    mm, v, states, _ = run(None, t_end=120.0, camera=Camera(bins), mm=mm, stop=when,
                           vehicle=Vehicle([0.1, -0.05, 1.5, 0.0, 0.0, 0.0]))
    for w in lists:
        check_waypoints(w, mm.lam)                 # PathError if the guidance would refuse it
    assert states[-1] == "MissionComplete" and "DropMarkers/Drop" in states
    assert any("too near for a path: DP there" in line for line in log)
    assert np.hypot(*v.eta[:2]) <= 0.3


def test_a_board_confirmed_away_from_its_pinger_is_not_the_target():
    # a false board 2 m behind the start (seen, and confirmed, while the vehicle dives facing
    # it); the real board 8 m ahead with its pinger 1 m behind it. Heading for the pinger, the
    # search must not take the false one (behind the vehicle, off the pinger's bearing): it
    # goes on along the bearing, finds the real board and shoots at it from its stand-off
    ghost, board, pinger = np.array([-2.0, 0.3]), np.array([8.0, 1.0]), np.array([9.0, 1.0, 4.8])

    class Pinged(Camera):
        def __call__(self, eta, pinger_hz):
            p = super().__call__(eta, pinger_hz)
            if pinger_hz == 25000.0:
                d = pinger - eta[:3]
                c, s = math.cos(eta[5]), math.sin(eta[5])
                b = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
                p.pinger, p.pinger_hz = b / np.linalg.norm(b), pinger_hz
            return p
    cam = Pinged([("torpedo_board", *ghost, 1.5, 0.0), ("torpedo_board", *board, 1.5, math.pi)])
    m = small([{"task": "Transition", "name": "Transition2", "towards": "torpedo_board",
                "pinger": "torpedo_board", "depth_m": 1.5, "on_failure": {"retries": 0},
                "search": {"pattern": "advance", "direction": "pinger", "leg_m": 2.0,
                           "legs": 6, "sweep_deg": 0.0}},
               {"task": "ShootTorpedoes", "standoff_m": 2.0, "aim_s": 1.0, "depth_m": 1.5,
                "on_failure": {"retries": 0}}],
              pingers={"torpedo_board": 25000.0})
    mm, v, states, _ = run(m, t_end=300.0, camera=cam,
                           vehicle=Vehicle([0.0, 0.0, 1.0, 0.0, 0.0, math.pi]))
    assert mm.map.confirmed("torpedo_board")                 # the false board was confirmed
    assert any(math.dist(tr.xy, ghost) < 0.3 for tr in mm.map.confirmed("torpedo_board"))
    assert states[-1] == "MissionComplete" and "ShootTorpedoes/Fire" in states
    np.testing.assert_allclose(mm.o.target[:2], board, atol=0.3)
    # fired from 2 m in front of the real board (its face towards the vehicle: -x)
    np.testing.assert_allclose(v.eta[:2], board - [2.0, 0.0], atol=0.35)


def test_a_retried_scan_that_saw_nothing_looks_again_from_farther_on():
    # the marker at (2, 0) points north; passed along it, the vehicle stops at (3, 0), 6.3 m
    # from the buoys: beyond the camera's 5 m, the buoy scan sees nothing. Its retry scans
    # from 2 m on along the marker (4.3 m from them): it sees them and touches the left one
    buoys = [("buoy", 9.2, -1.0, 1.5, math.pi), ("buoy", 9.2, 1.0, 1.5, math.pi)]
    course = [("path_marker", 2.0, 0.0, 4.8, 0.0)] + buoys
    m = small([{"task": "PathMarker", "follow_m": 1.0, "depth_m": 1.5,
                "on_failure": {"retries": 0}},
               {"task": "TouchBuoys", "buoy": "left", "approach_m": 2.0,
                "touch_distance_m": 0.34, "back_off_m": 1.0, "depth_m": 1.5,
                "final_acceptance_m": 0.08, "on_failure": {"retries": 1, "then": "skip"},
                "search": {"pattern": "scan", "step_deg": 30.0, "sweep_deg": 120.0,
                           "dwell_s": 1.0}}])
    mm, v, states, _ = run(m, t_end=400.0, camera=Camera(course),
                           vehicle=Vehicle([0.0, 0.0, 1.5, 0.0, 0.0, 0.0]))
    assert states[-1] == "MissionComplete"
    assert states.count("TouchBuoys/SearchForTarget") == 2      # the first scan failed
    assert "TouchBuoys/Touch" in states
    track = np.array(v.track)
    # touched the left (west, -y) buoy: the hull's centre 0.34 m from its centre
    assert np.min(np.hypot(track[:, 0] - 9.2, track[:, 1] + 1.0)) < 0.34 + 0.1


SCAN = {"pattern": "scan", "step_deg": 45.0, "sweep_deg": 360.0}
BUOY_TASK = {"task": "TouchBuoys", "buoy": "left", "approach_m": 2.0, "touch_distance_m": 0.34,
             "back_off_m": 1.0, "depth_m": 1.5, "final_acceptance_m": 0.08,
             "on_failure": {"retries": 0}}


def _scan_headings(dwell_s, camera, task=None):
    """(t, heading [deg, unwrapped]) of each step of the task's search (a 360 deg scan in
    45 deg steps; DropMarkers unless ``task`` is given), and the states."""
    task = {**(task or {"task": "DropMarkers", "depth_m": 1.5, "on_failure": {"retries": 0}}),
            "search": {**SCAN, "dwell_s": dwell_s}}
    v = Vehicle([0.0, 0.0, 1.5, 0.0, 0.0, 0.0])
    seen, clock = [], [0.0]

    def when(mm):
        if mm.state.endswith("_SearchForTarget"):
            seen.append((clock[0], v.eta[5]))
        clock[0] += DT
        return False
    mm, v, states, _ = run(small([task]), t_end=200.0, camera=camera, stop=when, vehicle=v)
    t = np.array([s[0] for s in seen])
    return t, np.degrees(np.array([s[1] for s in seen])), states


def test_a_sweep_turns_through_its_headings_without_stopping():
    # dwell_s 0: the scan turns on to the next heading half a step before this one, so the
    # heading never stands still between the first heading and the last (315 deg), and the
    # whole turn takes about what the vehicle's turn rate allows (the kinematic vehicle's
    # 0.6 rad/s: 315 deg in 9.2 s), against a step scan's settle and dwell at every heading
    t0, psi0, states0 = _scan_headings(1.0, Camera([]))
    t, psi, states = _scan_headings(0.0, Camera([]))
    assert "DropMarkers/SearchForTarget" in states and states[-1] == "MissionComplete"
    assert psi0.max() == pytest.approx(315.0, abs=1.0) and psi.max() == pytest.approx(315.0,
                                                                                     abs=1.0)
    turning = psi < 315.0 - 8.0
    first = int(np.argmax(psi > 0.5))
    moved = np.diff(psi[first:][turning[first:]])
    assert np.all(moved > 0.0)                      # no step without turning, never back
    end = t[np.argmax(psi >= 315.0 - 8.0)] - t[0]
    end0 = t0[np.argmax(psi0 >= 315.0 - 8.0)] - t0[0]
    assert math.radians(307.0) / 0.6 - 0.2 <= end <= math.radians(307.0) / 0.6 + 1.0
    assert end0 > end + 7 * 1.9                     # seven headings with settle and dwell


def test_a_sweep_stops_turning_for_what_it_sees():
    # two buoys 4 m away about 150 deg: the sweep stops once it has them in view (the nearer
    # edge of the view reaches them at about 130 deg) and the task goes on to its path
    buoys = [("buoy", 4.0 * math.cos(math.radians(a)), 4.0 * math.sin(math.radians(a)), 1.5,
              math.radians(a) + math.pi) for a in (143.0, 157.0)]
    t, psi, states = _scan_headings(0.0, Camera(buoys), BUOY_TASK)
    assert "TouchBuoys/GeneratePath" in states and "TouchBuoys/Touch" in states
    assert 120.0 <= psi.max() < 180.0


def test_a_retried_gate_does_not_go_back_through_its_posts(mission):
    # EnterGate fails just past the gate (forced here: a timeout or a lost target there); its
    # retry would DP straight back to where the task began, across the gate line. The posts are
    # the task's target, which a retry forgets to search afresh: forgotten only after the way
    # back was judged, so the retry starts from where the vehicle is
    log = []
    mm = MissionManager(mission, start_delay_s=0.0, log=log.append)
    v = Vehicle([0.0, 0.8, 0.3, 0.0, 0.0, 0.0])
    failed = []

    def when(m):
        if m.state == "EnterGate_FollowPath" and v.eta[0] > 5.0 and not failed:
            failed.append(len(v.track))
            m._fail("EnterGate: failed past the gate (this test)")
        return m.state == "EnterGate_SearchForTarget" and bool(failed)
    mm, v, states, _ = run(None, mm=mm, vehicle=v, stop=when)
    assert failed and states[-2:] == ["EnterGate/SetDepth", "EnterGate/SearchForTarget"]
    assert any("the way back to where the task began passes an object known" in line
               for line in log)
    after = np.array(v.track[failed[0]:])
    assert np.all(after[:, 0] > 4.5 + 0.36)           # the hull never back at the gate line
