"""Path planner geometry (vortex_supervisor/planner.py) against hand-worked cases."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vortex_supervisor.planner import (PlanError, approach_plan, arrived, choose, detour,
                                       gate_plan, heading_to, inside, leg, next_active,
                                       path_marker_plan, still_ahead)

# A gate 3 m wide across the north axis at x = 5: legs at y = -1.5 and +1.5, the divider 40 %
# from the western leg (y = -1.5 + 1.2 = -0.3). Looking north from the dock, the small section
# (1.2 m) is on the left (west), centred at y = -0.9; the large one (1.8 m) at y = +0.6.
POSTS = np.array([[5.0, 1.5], [5.0, -0.3], [5.0, -1.5]])


@pytest.mark.parametrize("section, y, width", [("small", -0.9, 1.2), ("large", 0.6, 1.8)])
def test_gate_section_centre_and_waypoints(section, y, width):
    plan = gate_plan(POSTS, 0.0, section, start=np.array([0.0, 0.0]), approach_m=2.0, pass_m=1.5)
    assert_allclose(plan.centre, [5.0, y], atol=1e-12)
    assert plan.width == pytest.approx(width)
    assert_allclose(plan.normal, [1.0, 0.0], atol=1e-12)
    assert_allclose(plan.waypoints, [[3.0, y], [5.0, y], [6.5, y]], atol=1e-12)


def test_gate_normal_points_away_from_the_vehicle_whichever_way_it_was_seen():
    # perceived with the opposite normal (yaw pi) from the same side: same plan
    a = gate_plan(POSTS, math.pi, "small", np.zeros(2), 2.0, 1.5)
    assert_allclose(a.normal, [1.0, 0.0], atol=1e-12)
    # from the far side the way through is south, and the small section is then on the right
    b = gate_plan(POSTS, 0.0, "small", np.array([10.0, 0.0]), 2.0, 1.5)
    assert_allclose(b.normal, [-1.0, 0.0], atol=1e-12)
    assert_allclose(b.centre, [5.0, -0.9], atol=1e-12)
    assert_allclose(b.waypoints[0], [7.0, -0.9], atol=1e-12)


def test_gate_with_a_false_post_and_a_turned_gate():
    rot = np.array([[math.cos(0.7), -math.sin(0.7)], [math.sin(0.7), math.cos(0.7)]])
    posts = np.vstack([POSTS - [5.0, 0.0], [[0.02, 0.9]]]) @ rot.T   # extra post at 80 %
    plan = gate_plan(posts, 0.7, "small", start=rot @ [-5.0, 0.0], approach_m=1.0, pass_m=1.0)
    assert_allclose(plan.centre, rot @ [0.0, -0.9], atol=0.02)
    with pytest.raises(PlanError, match="legs and the divider"):
        gate_plan(POSTS[:2], 0.0, "small", np.zeros(2), 1.0, 1.0)


def test_gate_line_keeps_the_same_sigmas_from_both_posts():
    # the small section's leg (y = -1.5) known to 0.02 m, its divider (y = -0.3) to 0.06 m; the
    # line keeps 0.4 m (hull and post) plus 0.05 m from each. By hand: 1.2 - 2 (0.45) = 0.3 m
    # to share as 0.02 k + 0.06 k, k = 3.75, the line at y = -1.5 + 0.45 + 0.075 = -0.975
    sig = np.array([0.05, 0.06, 0.02])
    plan = gate_plan(POSTS, 0.0, "small", np.zeros(2), 2.0, 1.5, sigmas=sig, keep_m=0.4,
                     allowance_m=0.05)
    assert plan.k == pytest.approx(3.75)
    assert_allclose(plan.centre, [5.0, -0.975], atol=1e-12)
    assert sorted(plan.section_posts) == [1, 2]
    # the oracle: of every line across the section (1 mm apart), the one whose least clearance
    # beyond 0.45 m in units of the nearer post's sigma is largest
    y = np.arange(-1.5, -0.3, 0.001)
    score = np.minimum((y + 1.5 - 0.45) / 0.02, (-0.3 - y - 0.45) / 0.06)
    assert plan.centre[1] == pytest.approx(y[np.argmax(score)], abs=1e-3)
    assert plan.k == pytest.approx(score.max(), abs=0.06)
    # equal sigmas: the middle of the section, as without them
    plan = gate_plan(POSTS, 0.0, "large", np.zeros(2), 2.0, 1.5, sigmas=np.full(3, 0.05),
                     keep_m=0.4)
    assert_allclose(plan.centre, [5.0, 0.6], atol=1e-12)
    assert plan.k == pytest.approx((1.8 - 0.8) / 0.1)


def test_path_marker_waypoints_along_the_second_section():
    wps = path_marker_plan(np.array([7.0, -0.4]), math.radians(45.0), np.array([6.0, -0.4]), 2.0)
    assert_allclose(wps, [[7.0, -0.4], [7.0 + math.sqrt(2), -0.4 + math.sqrt(2)]], atol=1e-12)
    # already over the bend: straight along the second section
    wps = path_marker_plan(np.array([7.0, -0.4]), 0.0, np.array([6.8, -0.4]), 2.0)
    assert_allclose(wps, [[9.0, -0.4]])


def test_a_plan_made_again_on_the_way_leaves_out_the_points_gone_by():
    # a bend at (0, 0), then 2 m north-east along the second section
    r = 1.0 / math.sqrt(2.0)
    wps = np.array([[0.0, 0.0], [2.0 * r, 2.0 * r]])
    # 0.5 m along the second section, 0.1 m beside it: the bend is behind, on to the end
    here = np.array([0.5 * r + 0.1 * r, 0.5 * r - 0.1 * r])
    assert_allclose(still_ahead(here, wps, 0.8), wps[1:])
    # ... but 1 m beside it (more than the tolerance) the bend is still to be passed
    here = np.array([0.5 * r + 1.0 * r, 0.5 * r - 1.0 * r])
    assert_allclose(still_ahead(here, wps, 0.8), wps)
    # before the bend (behind it on the second section's line): nothing passed
    assert_allclose(still_ahead(np.array([-0.3, -0.3]), wps, 0.8), wps)
    # the last point is never left out, even when passed
    assert_allclose(still_ahead(np.array([3.0, 3.0]), wps, 0.8), wps[1:])
    # the gate's passage [approach, centre, beyond] along +x: 1.2 m past the approach point
    # on the line goes on to the centre; past the centre, to the point beyond
    gate = np.array([[-2.0, 0.0], [0.0, 0.0], [2.0, 0.0]])
    assert_allclose(still_ahead(np.array([-0.8, 0.05]), gate, 0.15), gate[1:])
    assert_allclose(still_ahead(np.array([0.4, -0.05]), gate, 0.15), gate[2:])
    assert_allclose(still_ahead(np.array([-0.8, 0.3]), gate, 0.15), gate)


def test_choose_left_right_nearest():
    pts = np.array([[5.0, -1.0], [5.0, 1.0], [3.0, 0.2]])
    start = np.zeros(2)
    assert choose(pts, "left", start) == 0          # looking north at them, west is on the left
    assert choose(pts, "right", start) == 1
    assert choose(pts, "nearest", start) == 2
    assert choose(pts, "left", np.array([10.0, 0.0])) == 1   # from the north: east is left
    # from off to one side, still as seen looking at the pair
    assert choose(pts[:2], "left", np.array([4.0, 3.0])) == 0   # looking west-north-west
    with pytest.raises(PlanError):
        choose(np.zeros((0, 2)), "left", start)


def test_approach_plan_stands_off_on_the_line_of_sight():
    a = approach_plan(np.array([10.0, 0.0]), np.array([0.0, 0.0]), approach_m=2.0, final_m=0.45)
    assert_allclose(a.waypoints, [[8.0, 0.0], [9.55, 0.0]])
    assert a.facing == pytest.approx(0.0)
    near = approach_plan(np.array([1.0, 1.0]), np.zeros(2), approach_m=2.0, final_m=0.0)
    assert_allclose(near.waypoints, [[1.0, 1.0]])          # closer than the approach point
    assert near.facing == pytest.approx(math.pi / 4)


def test_helpers():
    assert heading_to([0, 0], [0, 1]) == pytest.approx(math.pi / 2)
    assert_allclose(leg([1.0, 1.0], math.pi, 2.0), [-1.0, 1.0], atol=1e-12)
    assert inside([0.3, 0.4], [0.0, 0.0], 0.5) and not inside([0.3, 0.41], [0, 0], 0.5)


def test_the_next_target_activates_in_its_circle_or_once_passed():
    dep, targets = [0.0, 0.0], [[5.0, 0.0], [10.0, 0.0], [10.0, 5.0]]
    assert next_active([3.9, 0.0], dep, targets, 0, 1.0) == 0          # outside the circle
    assert next_active([4.1, 0.0], dep, targets, 0, 1.0) == 1          # inside
    assert next_active([5.5, 2.0], dep, targets, 0, 1.0) == 1          # passed it, 2 m off
    assert next_active([10.0, 4.0], dep, targets, 0, 1.0) == 2         # several at once
    assert next_active([10.0, 4.0], dep, targets, 2, 1.0) == 2         # the last stays
    assert not arrived([10.0, 4.8], targets, 1, 0.3)                    # not active yet
    assert arrived([10.1, 4.8], targets, 2, 0.3) and not arrived([10.0, 4.6], targets, 2, 0.3)


def test_detour_round_an_object_the_leg_would_graze():
    # a leg north along y = 0 past an object at (5, 0.5) with 1.5 m clearance: the waypoint goes
    # round it on the west (the leg passes it on that side), 1.2 x 1.5 m from it
    d = detour(np.array([0.0, 0.0]), np.array([10.0, 0.0]), np.array([[5.0, 0.5]]),
               np.array([1.5]))
    assert_allclose(d, [5.0, 0.5 - 1.8])
    assert detour(np.zeros(2), np.array([10.0, 0.0]), np.array([[5.0, 2.0]]), np.array([1.5])) \
        is None                                              # passes it far enough
    assert detour(np.zeros(2), np.array([10.0, 0.0]), np.array([[12.0, 0.0]]),
                  np.array([1.5])) is None                   # beyond the end of the leg


def test_buildable_leaves_out_a_waypoint_the_c3_path_cannot_take():
    # (from a study run: a detour point 0.15 m past the start, then a 2.9 m leg turning away:
    # the tangent of the first segment vanishes for lambda = 0.35)
    from vortex_guidance.path import PathError, check_waypoints
    from vortex_supervisor.planner import buildable
    start = np.array([-5.1386, -9.3551])
    targets = np.array([[-5.2326, -9.4655], [-7.4973, -11.21]])
    with pytest.raises(PathError):
        check_waypoints(np.vstack([start, targets]), 0.35)
    kept, dropped = buildable(start, targets, 0.35)
    assert dropped == 1
    np.testing.assert_array_equal(kept, targets[1:])       # the last target is kept
    check_waypoints(np.vstack([start, kept]), 0.35)         # and the path builds
    # a path that builds is left as it is
    fine = np.array([[2.0, 0.0], [4.0, 1.0], [6.0, 1.0]])
    kept, dropped = buildable(np.zeros(2), fine, 0.35)
    assert dropped == 0
    np.testing.assert_array_equal(kept, fine)


def test_buildable_refuses_a_single_segment_too_short_for_lambda():
    # A straight segment of length d (both tangents along it, p'' = p''' = 0 at its ends) is
    # p(theta) = lambda theta + (d - lambda) h(theta), h = 35 t^4 - 84 t^5 + 70 t^6 - 20 t^7,
    # h' = 140 t^3 (1 - t)^3 <= 140 / 64: p' keeps its sign only for d >= lambda (1 - 64/140).
    from vortex_supervisor.planner import buildable
    lam = 0.35
    d_min = lam * (1.0 - 64.0 / 140.0)                       # 0.19 m
    kept, dropped = buildable(np.zeros(2), np.array([[d_min - 0.01, 0.0]]), lam)
    assert kept.shape == (0, 2) and dropped == 1              # not even the last target
    kept, dropped = buildable(np.zeros(2), np.array([[d_min + 0.01, 0.0]]), lam)
    assert_allclose(kept, [[d_min + 0.01, 0.0]]) and dropped == 0
    # a last leg of 0.1 m after a point 1 m out: that point goes, the 1.1 m segment builds
    kept, dropped = buildable(np.zeros(2), np.array([[1.0, 0.0], [1.1, 0.0]]), lam)
    assert_allclose(kept, [[1.1, 0.0]]) and dropped == 1
