"""Random RoboSub 2019 courses (thesis sec. 2.6): a world file drawn from a seed, laid out the
way the mission needs it (no ROS; numpy only).

The course is built in a frame of its own (launch point at the origin, heads along +x), one
task after the other, each placed relative to the one before within the ranges of
:data:`RULES`; then the whole course, basin and dock included, is turned by a random angle into
odom (so north, and with it every heading, differs from course to course). A draw that breaks
a rule (an object closer than 2 m to the basin's wall, a leg of the course that passes another
task, an overlap, an obstacle whose path comes near an object) is thrown away and the next one
drawn from the same generator, so a seed always gives the same course. Numbers are rounded to
the millimetre (and the degree to a thousandth) before the course is checked, so the file
:func:`world_yaml` writes is the course that was checked, byte for byte the same for a seed.

What the rules are and why: ``docs/robosub_world.md`` ("Generated courses").
"""
from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import yaml

from vortex_common.config import ConfigError

#: The prefix that names a generated course instead of a file (``world: generated:17``).
PREFIX = "generated:"
#: Largest seed [-]: the seeds of numpy's default_rng are any integer >= 0; this bound keeps
#: them in the range every other seed of the stack takes (perception, studies).
SEED_MAX = 2**31 - 1
#: Draws tried before a seed is given up (about one draw in six passes every rule).
MAX_TRIES = 2000

#: The ranges the course is drawn from ([low, high], uniform; m and deg). The first block holds
#: the rules of the mission that test_world checks on every course; the rest shape the course.
RULES: dict[str, tuple[float, float]] = {
    # gate ahead of the dock, within a scan's reach of the launch point
    "gate_distance_m": (4.0, 4.7),           # launch point -> gate centre (rule: 4-6 m)
    "gate_bearing_deg": (4.0, 15.0),         # off the heads direction, either side (rule: < 20;
                                             # not 0: tails points away from the gate's side)
    "gate_rotation_deg": (-20.0, 20.0),      # the gate's normal off the bearing to it
    # path marker 1 behind the chosen (small) section, its second section pointing at the buoys
    "marker1_beyond_m": (1.8, 2.8),          # beyond the gate along its normal (rule: 1.5-3)
    "marker1_lateral_m": (-0.3, 0.3),        # off the small section's centre line
    "first_section_deg": (-10.0, 10.0),      # the first section off the gate's normal
    "buoys_along_m": (4.5, 6.5),             # marker -> middle of the buoys (rule: 4-7)
    "buoys_aim_deg": (-5.0, 5.0),            # the pair off the second section (rule: < 10)
    "buoy_spacing_m": (1.6, 2.4),            # between the buoys (rule: 1.5-2.5)
    "buoy_depth_m": (1.3, 1.9),
    "buoy_face_deg": (-15.0, 15.0),          # faces off square to the approach
    "buoy_rpm": (1.0, 5.0),                  # the three-sided buoy, either way (sec. 2.6)
    # path marker 2 just after the buoys, pointing at the bins
    "marker2_after_m": (1.8, 2.8),           # middle of the buoys -> marker 2 (rule: <= 3)
    "marker2_direction_deg": (-35.0, 35.0),  # off the approach to the buoys
    "bins_along_m": (4.5, 6.5),              # marker 2 -> the bins' frame (rule: 4-7)
    "bins_aim_deg": (-5.0, 5.0),
    "bins_yaw_deg": (0.0, 180.0),            # the frame's long axis
    # the torpedo board with its pinger, the octagon with its own
    "board_distance_m": (6.5, 9.5),          # bins -> board (rule: 6-10)
    "board_direction_deg": (-60.0, 60.0),    # off the way along marker 2
    "board_facing_deg": (-20.0, 20.0),       # its normal off the bearing back to the bins
    "board_depth_m": (1.7, 2.3),             # its centre
    "pinger_behind_m": (0.8, 1.5),           # behind the board, on the bottom (rule: <= 2)
    "octagon_distance_m": (8.5, 11.5),       # board -> octagon (rule: 8-12)
    "octagon_direction_deg": (-75.0, 75.0),  # off the way from the bins to the board
    # the dock and the course's place in odom
    "dock_edge_deg": (-15.0, 15.0),          # the dock's edge off square to the basin's wall
    "north_deg": (0.0, 360.0),               # the course turned by this in odom
    # moving obstacles, each crossing one leg of the course
    "obstacle_radius_m": (0.25, 0.45),
    "obstacle_depth_m": (1.2, 1.8),          # about the mission's depth
    "obstacle_speed_mps": (0.15, 0.35),
    "obstacle_start_s": (5.0, 150.0),
    "obstacle_half_path_m": (2.5, 4.0),      # each side of the leg
    "obstacle_cross_deg": (-30.0, 30.0),     # off square to the leg
    "obstacle_at": (0.35, 0.65),             # where along the leg it crosses
}
#: Chance that an obstacle goes back and forth (loop) rather than crossing once.
OBSTACLE_LOOP_PROBABILITY = 0.3
#: Objects (their reference points) keep this far from the basin's wall [m] (test_world's rule).
WALL_CLEARANCE_M = 2.0
#: A straight leg between two tasks keeps this far (horizontally) from every other task [m]:
#: from the tasks just before and just after it (which lie close to its ends by the rules
#: above) the smaller distance.
LEG_CLEARANCE_M = (2.5, 1.5)
#: Tasks that do not follow each other keep their centres this far apart horizontally [m].
TASK_SEPARATION_M = 4.0
#: After touching either buoy and backing off, marker 2 is within the bottom camera's reach [m].
MARKER2_REACH_M = 4.8
#: An obstacle's path keeps this far from every object [m], and from the launch point.
OBSTACLE_CLEARANCE_M = (1.0, 3.0)

# Fixed dimensions, as the shipped layouts (config/worlds/robosub_2019.yaml cites them).
BASIN = ((-3.0, -15.0), (42.0, -15.0), (42.0, 15.0), (-3.0, 15.0))   # a quarter of TRANSDEC
BOTTOM_M = 4.88
DOCK = ((-0.6, -2.5), (-3.0, -2.5), (-3.0, 2.5), (-0.6, 2.5))          # edge at x = -0.6
GATE = {"width_m": 3.048, "leg_height_m": 1.524, "top_depth_m": 0.3, "small_fraction": 0.4,
        "pipe_diameter_m": 0.05}
MARKER = {"section_length_m": 1.219, "section_width_m": 0.152, "thickness_m": 0.02}
BUOY = {"width_m": 0.61, "height_m": 1.22, "thickness_m": 0.05}
BINS = {"bin_size_m": [0.6, 0.45, 0.3], "spacing_m": 0.7}
BOARD = {"width_m": 1.22, "height_m": 1.22, "thickness_m": 0.05}
OCTAGON = {"diameter_m": 2.74, "pipe_diameter_m": 0.1}
#: The pingers' frequencies: the mission file selects them by these (robosub_2019.yaml).
PINGER_HZ = (25000.0, 30000.0)
#: The depth a generated scenario's vehicle works at (the mission file's default) [m].
MISSION_DEPTH_M = 1.5
#: Distance of the vehicle's centre from the buoy when it touches, and its back-off [m]
#: (config/missions/robosub_2019.yaml).
TOUCH_M, BACK_OFF_M = 0.34, 1.5


def unit(deg: float) -> np.ndarray:
    """(2,) unit vector of the heading ``deg`` [deg]."""
    a = math.radians(deg)
    return np.array([math.cos(a), math.sin(a)])


def heading_deg(v: np.ndarray) -> float:
    """Heading [deg] of the (2,) vector ``v``."""
    return math.degrees(math.atan2(v[1], v[0]))


def parse_seed(value: Any, where: str = "seed") -> int:
    """A seed from a number or its text: an integer in 0..SEED_MAX; ConfigError naming ``where``."""
    if isinstance(value, str):
        text = value.strip()
        if not text.isdigit():
            raise ConfigError(f"{where}: '{value}' is not a seed (an integer in 0..{SEED_MAX})")
        value = int(text)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
            or not 0 <= value <= SEED_MAX:
        raise ConfigError(f"{where}: {value!r} is not a seed (an integer in 0..{SEED_MAX})")
    return int(value)


def seed_of(name: str) -> int | None:
    """The seed of a ``generated:N`` world name, None for any other name; ConfigError for a
    ``generated:`` name with a bad seed."""
    if not isinstance(name, str) or not name.startswith(PREFIX):
        return None
    return parse_seed(name[len(PREFIX):], f"{name}: the seed after '{PREFIX}'")


# ----------------------------------------------------------------------------- the draw
class _Draw:
    """One attempt: draws from ``rng`` by rule name, and the course built so far (local frame)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def u(self, rule: str) -> float:
        lo, hi = RULES[rule]
        return float(self.rng.uniform(lo, hi))

    def sign(self) -> float:
        return 1.0 if self.rng.random() < 0.5 else -1.0


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip((p - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def _course(d: _Draw, heads: float) -> dict[str, Any] | None:
    """The course in the local frame (the basin's wall behind the dock along y; ``heads`` [deg]
    the coin flip's heads heading), as world-file fields with numpy values, or None when it
    breaks a layout rule."""
    # gate: ahead of the dock, a little to one side, turned
    gate_bearing = heads + d.sign() * d.u("gate_bearing_deg")
    gate_c = d.u("gate_distance_m") * unit(gate_bearing)
    gate_yaw = gate_bearing + d.u("gate_rotation_deg")
    small = "left" if d.rng.random() < 0.5 else "right"
    n, right = unit(gate_yaw), unit(gate_yaw + 90.0)
    w = 0.5 * GATE["width_m"]
    divider = -w + GATE["small_fraction"] * 2 * w if small == "left" else w - GATE["small_fraction"] * 2 * w
    small_mid = 0.5 * (divider + (-w if small == "left" else w))
    posts = [gate_c + right * y for y in (-w, divider, w)]
    post_z = GATE["top_depth_m"] + 0.5 * GATE["leg_height_m"]
    start = np.r_[0.0, 0.0, MISSION_DEPTH_M]
    if min(np.linalg.norm(np.r_[p, post_z] - start) for p in posts) > 4.8:
        return None                                        # a scan from the start sees a post
    # path marker 1 behind the small section; its second section turned +-45 deg at the buoys
    m1 = gate_c + right * (small_mid + d.u("marker1_lateral_m")) + n * d.u("marker1_beyond_m")
    m1_first = gate_yaw + d.u("first_section_deg")
    m1_turn = 45.0 * d.sign()
    m1_second = m1_first + m1_turn
    approach = m1_second + d.u("buoys_aim_deg")
    pair = m1 + d.u("buoys_along_m") * unit(approach)
    spacing = d.u("buoy_spacing_m")
    across = unit(approach + 90.0)
    three_first = d.rng.random() < 0.5
    buoy_xy = [pair - 0.5 * spacing * across, pair + 0.5 * spacing * across]
    buoy_z = [d.u("buoy_depth_m"), d.u("buoy_depth_m")]
    face = approach + 180.0                                # facing the marker
    buoy_yaw = [face + d.u("buoy_face_deg"), face + d.u("buoy_face_deg")]
    rpm = d.sign() * d.u("buoy_rpm")
    # path marker 2 after the buoys; its second section at the bins
    m2_first = approach + d.u("marker2_direction_deg")
    m2 = pair + d.u("marker2_after_m") * unit(m2_first)
    m2_turn = 45.0 * d.sign()
    m2_second = m2_first + m2_turn
    bins_dir = m2_second + d.u("bins_aim_deg")
    frame = m2 + d.u("bins_along_m") * unit(bins_dir)
    bins_yaw = d.u("bins_yaw_deg")
    lids = ["open", "closed"] if d.rng.random() < 0.5 else ["closed", "open"]
    # the board, facing the bins, its pinger behind it; the octagon on from there
    board_dir = m2_second + d.u("board_direction_deg")
    board = frame + d.u("board_distance_m") * unit(board_dir)
    board_yaw = heading_deg(frame - board) + d.u("board_facing_deg")
    board_z = d.u("board_depth_m")
    pinger = board - d.u("pinger_behind_m") * unit(board_yaw)
    octagon = board + d.u("octagon_distance_m") * unit(heading_deg(board - frame)
                                                       + d.u("octagon_direction_deg"))
    # marker 2 within the bottom camera's reach after either buoy is touched and backed off
    for b in buoy_xy:
        back = b - (TOUCH_M + BACK_OFF_M) * unit(approach)
        if np.linalg.norm(m2 - back) > MARKER2_REACH_M:
            return None
    # tasks in order (centres), their legs clear of the other tasks, their centres apart
    tasks = [("dock", np.zeros(2)), ("gate", gate_c), ("marker1", m1), ("buoys", pair),
             ("marker2", m2), ("bins", frame), ("board", board), ("octagon", octagon)]
    points = {"gate": posts, "marker1": [m1], "buoys": buoy_xy, "marker2": [m2],
              "bins": [frame], "board": [board, pinger], "octagon": [octagon], "dock": []}
    far, near = LEG_CLEARANCE_M
    for k in range(len(tasks) - 1):
        a, b = tasks[k][1], tasks[k + 1][1]
        for j, (name, _) in enumerate(tasks):
            if j in (k, k + 1):
                continue
            clear = near if j in (k - 1, k + 2) else far
            if any(_segment_distance(p, a, b) < clear for p in points[name]):
                return None
    for i in range(len(tasks)):
        for j in range(i + 2, len(tasks)):
            if np.linalg.norm(tasks[i][1] - tasks[j][1]) < TASK_SEPARATION_M:
                return None
    return {"gate": (gate_c, gate_yaw, small), "m1": (m1, m1_first, m1_turn),
            "buoys": (buoy_xy, buoy_z, buoy_yaw, three_first, rpm),
            "m2": (m2, m2_first, m2_turn), "bins": (frame, bins_yaw, lids),
            "board": (board, board_yaw, board_z, pinger), "octagon": octagon,
            "legs": [(tasks[k][1], tasks[k + 1][1]) for k in range(2, len(tasks) - 1)]}


def _r(x: float, nd: int = 3) -> float:
    """Rounded to ``nd`` decimals, no -0.0 (the file's text must not depend on a sign of 0)."""
    return round(float(x), nd) + 0.0


def _xy(R: np.ndarray, p: np.ndarray) -> list[float]:
    q = R @ np.asarray(p, dtype=float)
    return [_r(q[0]), _r(q[1])]


def _yaw(north: float, deg: float) -> float:
    return _r((deg + north) % 360.0)


def _world_dict(seed: int, c: dict[str, Any], north: float, dock_edge: float,
                obstacles: list[dict[str, Any]]) -> dict[str, Any]:
    """The world-file mapping of a local course turned by ``north`` [deg] into odom."""
    a = math.radians(north)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    e = math.radians(dock_edge)
    Rd = np.array([[math.cos(e), -math.sin(e)], [math.sin(e), math.cos(e)]])
    gate_c, gate_yaw, small = c["gate"]
    m1, m1_first, m1_turn = c["m1"]
    buoy_xy, buoy_z, buoy_yaw, three_first, rpm = c["buoys"]
    m2, m2_first, m2_turn = c["m2"]
    frame, bins_yaw, lids = c["bins"]
    board, board_yaw, board_z, pinger = c["board"]
    buoys = []
    for k in range(2):
        three = (k == 0) == three_first
        b = {"center_m": [*_xy(R, buoy_xy[k]), _r(buoy_z[k])],
             "kind": "three_sided" if three else "two_sided", "yaw_deg": _yaw(north, buoy_yaw[k])}
        if three:
            b["rpm"] = _r(rpm)
        buoys.append({**b, **BUOY})
    return {
        "name": f"generated_{seed}",
        "description": (f"RoboSub 2019 course drawn from seed {seed} (vortex-world generate): "
                        f"small section {small}, markers turning "
                        f"{'right' if m1_turn > 0 else 'left'} then "
                        f"{'right' if m2_turn > 0 else 'left'}, {len(obstacles)} obstacle(s)"),
        "basin": {"outline_m": [_xy(R, p) for p in BASIN], "bottom_depth_m": BOTTOM_M},
        "dock": {"outline_m": [_xy(R, Rd @ np.array(p)) for p in DOCK], "launch_point_m": [0.0, 0.0],
                 "edge_yaw_deg": _yaw(north, 90.0 + dock_edge)},
        "gate": {"center_m": _xy(R, gate_c), "yaw_deg": _yaw(north, gate_yaw),
                 "width_m": GATE["width_m"], "leg_height_m": GATE["leg_height_m"],
                 "top_depth_m": GATE["top_depth_m"], "small_section": small,
                 "small_fraction": GATE["small_fraction"],
                 "pipe_diameter_m": GATE["pipe_diameter_m"]},
        "path_markers": [{"bend_m": _xy(R, m1), "first_yaw_deg": _yaw(north, m1_first),
                          "turn_deg": m1_turn, **MARKER},
                         {"bend_m": _xy(R, m2), "first_yaw_deg": _yaw(north, m2_first),
                          "turn_deg": m2_turn, **MARKER}],
        "buoys": buoys,
        "bins": {"center_m": _xy(R, frame), "yaw_deg": _yaw(north, bins_yaw), **BINS,
                 "lids": list(lids)},
        "torpedo_board": {"center_m": [*_xy(R, board), _r(board_z)],
                          "yaw_deg": _yaw(north, board_yaw), **BOARD,
                          "pinger": {"position_m": [*_xy(R, pinger), BOTTOM_M],
                                     "frequency_hz": PINGER_HZ[0]}},
        "octagon": {"center_m": _xy(R, c["octagon"]), **OCTAGON,
                    "pinger": {"frequency_hz": PINGER_HZ[1]}},
        "obstacles": [{**ob, "waypoints_m": [_xy(R, p) for p in ob["waypoints_m"]]}
                      for ob in obstacles],
    }


def _obstacles(d: _Draw, legs: list[tuple[np.ndarray, np.ndarray]]) -> list[dict[str, Any]]:
    """One or two obstacles (local frame), each crossing a different leg of the course after
    marker 1: where along it, at what angle, how far, how fast, from when, once or back and
    forth."""
    count = int(d.rng.integers(1, 3))
    order = d.rng.permutation(len(legs))[:count]
    out = []
    for j, k in enumerate(sorted(int(i) for i in order)):
        a, b = legs[k]
        p = a + d.u("obstacle_at") * (b - a)
        cross = heading_deg(b - a) + 90.0 * d.sign() + d.u("obstacle_cross_deg")
        ends = [p - d.u("obstacle_half_path_m") * unit(cross),
                p + d.u("obstacle_half_path_m") * unit(cross)]
        out.append({"name": ("diver", "rov")[j], "radius_m": _r(d.u("obstacle_radius_m")),
                    "depth_m": _r(d.u("obstacle_depth_m")), "waypoints_m": ends,
                    "speed_mps": _r(d.u("obstacle_speed_mps")),
                    "start_s": _r(d.u("obstacle_start_s"), 1),
                    "loop": bool(d.rng.random() < OBSTACLE_LOOP_PROBABILITY)})
    return out


def _acceptable(data: dict[str, Any], seed: int) -> bool:
    """The checks of a world file, the basin clearance of every object, and the obstacles'
    clearance from the objects and the launch point, on the rounded course."""
    from .shapes import Capsule, shapes_distance
    from .world import world_from_dict
    try:
        w = world_from_dict(data, f"{PREFIX}{seed}")
    except ConfigError:
        return False
    for o in w.objects:
        if not w.basin.contains(o.position[None, :2], WALL_CLEARANCE_M)[0]:
            return False
    near, launch = OBSTACLE_CLEARANCE_M
    for ob in w.obstacles:
        pts, _ = ob._legs
        path = tuple(Capsule(np.r_[pts[j], ob.depth], np.r_[pts[j + 1], ob.depth], ob.radius)
                     for j in range(len(pts) - 1))
        if any(shapes_distance(path, o.swept_shape(), 0.05) < near for o in w.objects):
            return False
        if any(_segment_distance(w.dock.launch_point, pts[j], pts[j + 1]) < launch
               for j in range(len(pts) - 1)):
            return False
    return True


@functools.lru_cache(maxsize=64)
def _generate(seed: int) -> str:
    rng = np.random.default_rng(seed)
    for _ in range(MAX_TRIES):
        d = _Draw(rng)
        north, dock_edge = d.u("north_deg"), d.u("dock_edge_deg")
        c = _course(d, dock_edge)
        if c is None:
            continue
        obstacles = _obstacles(d, c["legs"])
        data = _world_dict(seed, c, north, dock_edge, obstacles)
        if _acceptable(data, seed):
            return _text(seed, data)
    raise ConfigError(f"seed {seed}: no course satisfied the rules in {MAX_TRIES} draws")


def _text(seed: int, data: dict[str, Any]) -> str:
    head = (f"# A RoboSub 2019 course drawn from seed {seed}: vortex-world generate --seed {seed}\n"
            "# (vortex_sim/world_gen.py; the rules: docs/robosub_world.md, \"Generated courses\").\n"
            "# Frame odom NED [m], yaw [deg] from north towards east; format: docs/world.md;\n"
            "# the dimensions are those of config/worlds/robosub_2019.yaml (sources there).\n")
    return head + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


def world_yaml(seed: Any) -> str:
    """The world file of the course of ``seed`` (an integer in 0..SEED_MAX), as text: the same
    text for the same seed."""
    return _generate(parse_seed(seed))


def world_dict(seed: Any) -> dict[str, Any]:
    """The world-file mapping of the course of ``seed`` (what :func:`world_yaml` writes)."""
    return yaml.safe_load(world_yaml(seed))


__all__ = ["PREFIX", "RULES", "SEED_MAX", "parse_seed", "seed_of", "world_dict", "world_yaml"]
