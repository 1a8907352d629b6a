"""Path planning of the mission manager (thesis sec. 3.5.1 and 5.2.1): perceived targets -> the
next one or few waypoints, the circle of acceptance that activates the next, and the table of
past segments (no ROS).

World frame odom, NED [m]; yaw [rad] from north towards east. The perception conventions the
geometry relies on (docs/perception.md, "What a pose is, per class"): the gate is seen as its posts (two legs and
the divider, the small section being the gap between the divider and the nearer leg), a path
marker as its bend with the yaw of its second section, buoys and the torpedo board as their
centres, bins as the centres of their openings.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class PlanError(ValueError):
    """The perceived targets do not allow a plan (too few gate posts, no buoy, ...)."""


def unit(yaw: float) -> np.ndarray:
    """(2,) unit vector of heading ``yaw`` [rad] in odom (north, east)."""
    return np.array([math.cos(yaw), math.sin(yaw)])


def heading_to(a, b) -> float:
    """Heading [rad] of the chord from ``a`` to ``b`` (2,)."""
    d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    return math.atan2(d[1], d[0])


@dataclass(frozen=True)
class GatePlan:
    """The gate as the planner sees it: the point of the chosen section the path passes, the unit
    normal pointing the way through (away from the vehicle), the section's width, the
    waypoints, the indices of the section's two posts in the posts given, and the clearance
    ``k`` the line keeps from each of them in units of its standard deviation (inf without
    standard deviations)."""

    centre: np.ndarray
    normal: np.ndarray
    width: float
    waypoints: np.ndarray
    section_posts: tuple[int, int] = (-1, -1)
    k: float = math.inf


def gate_plan(posts: np.ndarray, yaw: float, section: str, start: np.ndarray,
              approach_m: float, pass_m: float, sigmas=None, keep_m: float = 0.0,
              allowance_m: float = 0.0) -> GatePlan:
    """Waypoints through the ``section`` ("small" or "large") of the gate.

    Parameters
    ----------
    posts : (k, 2) the perceived posts (k >= 3): the legs and the divider [m]
    yaw : the gate normal's heading as perceived [rad] (its sign does not matter)
    start : (2,) where the path starts (the vehicle's held position) [m]
    approach_m, pass_m : the waypoints lie this far before and after the section centre [m]
    sigmas : (k,) the posts' position standard deviations per axis [m] (None: the line passes
        the section's middle)
    keep_m : centre distance the line must keep from a post: hull and post radius [m]
    allowance_m : what the vehicle may stray from the line [m]

    Returns the plan with waypoints [c - approach n, c, c + pass n] (3, 2), c on the gate line.
    The legs are the outermost posts along the gate; the divider the inner post nearest to a
    40 / 60 split (extra posts, e.g. a false detection, are ignored). With ``sigmas`` the line
    lies where its clearance to each of the section's posts p, q (beyond ``keep_m`` and
    ``allowance_m``) is the same number k of the post's standard deviations,
    (x - x_p - d) / sigma_p = (x_q - x - d) / sigma_q with d = keep_m + allowance_m: the line
    that maximises the least of the two in units of sigma.
    """
    posts = np.asarray(posts, dtype=float).reshape(-1, 2)
    if len(posts) < 3:
        raise PlanError(f"gate: need its two legs and the divider, {len(posts)} posts seen")
    n = unit(yaw)
    centre_all = posts.mean(axis=0)
    if float(n @ (centre_all - np.asarray(start, dtype=float))) < 0.0:
        n = -n                                         # the way through: away from the vehicle
    a = np.array([-n[1], n[0]])                        # along the gate
    proj = posts @ a
    order = np.argsort(proj)
    span = float(proj[order[-1]] - proj[order[0]])
    if span < 0.5:
        raise PlanError(f"gate: the posts span only {span:.2f} m")
    inner = order[1:-1]
    frac = (proj[inner] - proj[order[0]]) / span
    k = inner[int(np.argmin(np.minimum(np.abs(frac - 0.4), np.abs(frac - 0.6))))]
    gaps = ((int(order[0]), int(k)), (int(k), int(order[-1])))
    widths = [float(proj[j] - proj[i]) for i, j in gaps]
    g = int(np.argmin(widths)) if section == "small" else int(np.argmax(widths))
    i, j = gaps[g]
    x, kk = 0.5 * (proj[i] + proj[j]), math.inf
    if sigmas is not None:
        s = np.asarray(sigmas, dtype=float).reshape(-1)
        sp, sq = max(float(s[i]), 1e-6), max(float(s[j]), 1e-6)
        d = float(keep_m) + float(allowance_m)
        kk = (widths[g] - 2.0 * d) / (sp + sq)
        x = float(proj[i]) + d + kk * sp
    # the point on the gate line (the posts' mean offset along the normal)
    c = x * a + n * float(centre_all @ n)
    wps = np.array([c - approach_m * n, c, c + pass_m * n])
    return GatePlan(centre=c, normal=n, width=widths[g], waypoints=wps, section_posts=(i, j),
                    k=kk)


def path_marker_plan(bend: np.ndarray, yaw2: float, start: np.ndarray, follow_m: float,
                     min_leg_m: float = 0.6) -> np.ndarray:
    """Waypoints that pass the path marker along its second section: over the bend, then
    ``follow_m`` along the second section's heading ``yaw2``. When the vehicle is already
    within ``min_leg_m`` of the bend the bend is left out (a segment that short would turn on
    the spot). Returns (k, 2)."""
    bend = np.asarray(bend, dtype=float)
    d = unit(yaw2)
    end = bend + follow_m * d
    if np.linalg.norm(bend - np.asarray(start, dtype=float)) < min_leg_m:
        return end[None, :]
    return np.array([bend, end])


def still_ahead(start, waypoints, off_m: float) -> np.ndarray:
    """``waypoints`` (m, 2) less the leading ones the vehicle at ``start`` (2,) has already
    passed: w_k (not the last) is passed when ``start`` lies beyond it on the leg to w_{k+1}
    (its projection on that leg is past w_k) within ``off_m`` [m] of the leg's line. A plan
    made again on the way (after a stop, a hold, an evasion) goes on from where the vehicle
    is instead of back to a point it went by (the path marker's bend, the gate's approach
    point): back there and round again is a turn on the spot, twice."""
    wp = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    p = np.asarray(start, dtype=float).reshape(2)
    k = 0
    while k < len(wp) - 1:
        ab = wp[k + 1] - wp[k]
        L = float(np.hypot(ab[0], ab[1]))
        if L < 1e-9:
            k += 1
            continue
        u = ab / L
        d = p - wp[k]
        if float(d @ u) <= 0.0 or abs(float(d[0] * u[1] - d[1] * u[0])) > off_m:
            break
        k += 1
    return wp[k:]


def choose(points: np.ndarray, which: str, start: np.ndarray) -> int:
    """Index of the point ``which`` ("left", "right", "nearest") as seen from ``start`` looking
    at the points' centroid (left = port: counter-clockwise seen from above, in NED)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        raise PlanError("nothing to choose from")
    rel = pts - np.asarray(start, dtype=float)
    if which == "nearest":
        return int(np.argmin(np.hypot(rel[:, 0], rel[:, 1])))
    c = rel.mean(axis=0)
    a = c / max(float(np.hypot(c[0], c[1])), 1e-12)
    side = a[0] * rel[:, 1] - a[1] * rel[:, 0]       # > 0: to starboard (NED: right)
    return int(np.argmin(side)) if which == "left" else int(np.argmax(side))


@dataclass(frozen=True)
class ApproachPlan:
    """A stand-off approach to a point target: waypoints to the stand-off point on the line from
    the vehicle to the target, the point itself (the touch or hover point), and the heading to
    face the target."""

    target: np.ndarray
    waypoints: np.ndarray
    facing: float


def approach_plan(target: np.ndarray, start: np.ndarray, approach_m: float,
                  final_m: float) -> ApproachPlan:
    """Waypoints [target - approach_m d, target - final_m d] with d the unit chord from ``start``
    to ``target``: the approach point, then the point ``final_m`` short of the target (0: the
    target itself). When the vehicle is already closer than the approach point, only the final
    point."""
    target = np.asarray(target, dtype=float)
    start = np.asarray(start, dtype=float)
    rel = target - start
    dist = float(np.hypot(rel[0], rel[1]))
    if dist < 1e-6:
        raise PlanError("the target is where the vehicle is")
    d = rel / dist
    final = target - final_m * d
    if dist - approach_m < 0.6:
        wps = final[None, :]
    else:
        wps = np.array([target - approach_m * d, final])
    return ApproachPlan(target=target, waypoints=wps, facing=math.atan2(d[1], d[0]))


def leg(start: np.ndarray, heading: float, length: float) -> np.ndarray:
    """(2,) the end of a leg of ``length`` [m] from ``start`` along ``heading``."""
    return np.asarray(start, dtype=float) + length * unit(heading)


def _grazed(a: np.ndarray, b: np.ndarray, pts: np.ndarray, clearance: np.ndarray) -> np.ndarray:
    """Indices of ``pts`` the segment a-b passes closer than their clearance, in order along it
    (its end points excluded: a leg may start or end near an object on purpose)."""
    ab = b - a
    L2 = float(ab @ ab)
    if L2 < 1e-12 or not len(pts):
        return np.zeros(0, dtype=int)
    u = np.clip(((pts - a) @ ab) / L2, 0.0, 1.0)
    gap = np.hypot(*(pts - (a + u[:, None] * ab)).T)
    k = np.flatnonzero((gap < clearance) & (u > 0.0) & (u < 1.0))
    return k[np.argsort(u[k])]


def detour(start: np.ndarray, end: np.ndarray, points: np.ndarray,
           clearance: np.ndarray) -> np.ndarray | None:
    """A waypoint that takes the straight leg from ``start`` to ``end`` round the known objects
    ``points`` (k, 2) it would pass closer than their ``clearance`` (k,) [m], or None when it
    passes none (or no way round is clear). The waypoint lies beside the first such object, at
    1.2 times its clearance, on the side the leg passes it, else on the other side: the first
    whose two legs graze nothing."""
    a, b = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    clearance = np.asarray(clearance, dtype=float).reshape(-1)
    hit = _grazed(a, b, pts, clearance)
    if not hit.size:
        return None
    k = int(hit[0])
    ab = b - a
    n = np.array([-ab[1], ab[0]]) / float(np.hypot(*ab))      # left of the leg
    u = float(np.clip((pts[k] - a) @ ab / float(ab @ ab), 0.0, 1.0))
    side = 1.0 if float((a + u * ab - pts[k]) @ n) >= 0.0 else -1.0
    for sgn in (side, -side):
        w = pts[k] + sgn * 1.2 * clearance[k] * n
        if not _grazed(a, w, pts, clearance).size and not _grazed(w, b, pts, clearance).size \
                and np.all(np.hypot(*(pts - w).T) >= clearance):
            return w
    return None


def segment_distances(a: np.ndarray, b: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(k,) distance of each centre (k, 2) from the segment a-b [m]."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    ab = b - a
    L2 = float(ab @ ab)
    u = np.zeros(len(c)) if L2 < 1e-12 else np.clip(((c - a) @ ab) / L2, 0.0, 1.0)
    return np.hypot(*(c - (a + u[:, None] * ab)).T)


def needed(start: np.ndarray, goal: np.ndarray, centres: np.ndarray,
            need: np.ndarray) -> np.ndarray:
    """The centre distances a route must keep: ``need``, less where the start or the goal is
    already closer (a path may leave an object it starts next to, or end where it must: it must
    not come closer than it starts or ends)."""
    d_start = np.hypot(*(centres - start).T)
    d_goal = np.hypot(*(centres - goal).T)
    return np.minimum(need, np.minimum(d_start, d_goal) - 1e-3)


def route(start, goal, centres, need, margin: float = 0.25, corners: int = 8
          ) -> np.ndarray | None:
    """Waypoints (q, 2) from ``start`` to ``goal`` (the goal last) whose straight legs keep
    every centre (k, 2) at least its ``need`` (k,) [m] away: the goal alone when the direct leg
    is clear, else the shortest way over the corners of a polygon of ``corners`` vertices
    around each object (circumscribing a circle ``margin`` beyond its need), on the visibility
    graph of those corners (Dijkstra). None when no way is clear."""
    a, b = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    if not len(c):
        return b[None, :]
    R = needed(a, b, c, np.asarray(need, dtype=float).reshape(-1))

    def clear(p, q):
        return bool(np.all(segment_distances(p, q, c) >= R - 1e-9))
    if clear(a, b):
        return b[None, :]
    ang = 2.0 * math.pi * np.arange(corners) / corners
    ring = np.c_[np.cos(ang), np.sin(ang)] / math.cos(math.pi / corners)
    nodes = [a, b]
    for ci, ri in zip(c, R):
        for v in ci + (max(ri, 0.0) + margin) * ring:
            if np.all(np.hypot(*(c - v).T) >= R + 1e-6):
                nodes.append(v)
    P = np.array(nodes)
    n = len(P)
    dist = np.full(n, math.inf)
    prev = np.full(n, -1)
    dist[0] = 0.0
    done = np.zeros(n, dtype=bool)
    for _ in range(n):
        i = int(np.argmin(np.where(done, math.inf, dist)))
        if not math.isfinite(dist[i]) or i == 1:
            break
        done[i] = True
        for j in range(n):
            if done[j] or j == i:
                continue
            w = float(np.hypot(*(P[j] - P[i])))
            if dist[i] + w < dist[j] and clear(P[i], P[j]):
                dist[j] = dist[i] + w
                prev[j] = i
    if not math.isfinite(dist[1]):
        return None
    out, k = [], 1
    while k != 0:
        out.append(P[k])
        k = int(prev[k])
    return np.array(out[::-1])


def path_clearance(waypoints, lam: float, centres, need, per_segment: int = 24,
                   required=None) -> tuple[float, int]:
    """The least margin of the C3 path (sec. 6.1.2, as the path generator builds it) through
    ``waypoints`` (n+1, 2) over the centre distances ``need`` (k,) (reduced where the path
    starts or ends closer, or where one of the ``required`` points (j, 2) it must pass lies
    closer), and the index of the object where it is least [m]; (inf, -1) without objects.
    Negative: the path comes closer than it must."""
    from vortex_guidance.path import check_waypoints, sample_positions
    wp = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    if not len(c) or len(wp) < 2:
        return math.inf, -1
    R = needed(wp[0], wp[-1], c, np.asarray(need, dtype=float).reshape(-1))
    if required is not None:
        for q in np.asarray(required, dtype=float).reshape(-1, 2):
            R = np.minimum(R, np.hypot(*(c - q).T) - 1e-3)
    coef = check_waypoints(wp, lam)
    pts, _ = sample_positions(coef, np.linspace(0.0, 1.0, per_segment + 1))
    pts = pts.reshape(-1, 2)
    gap = np.hypot(pts[:, None, 0] - c[None, :, 0], pts[:, None, 1] - c[None, :, 1]) - R
    k = int(np.argmin(gap.min(axis=0)))
    return float(gap[:, k].min()), k


def buildable(start, targets, lam: float) -> tuple[np.ndarray, int]:
    """``targets`` (m, 2) less the waypoints the path generator could not build a C3 path
    through from ``start`` (2,) (sec. 6.1.2: a waypoint a few centimetres past the previous
    one, then a long turn, makes the tangent vanish for this lambda), and how many were
    dropped. The check is the path generator's own (:func:`~vortex_guidance.path.
    check_waypoints`, what its incremental ``add_waypoint`` refuses), so a list kept here is
    a list the guidance takes. Intermediate waypoints go first; the last target is kept
    unless even the single segment to it cannot be built (it is nearer ``start`` than the
    tangents of length lambda allow a straight segment: the result is then empty, every
    target dropped)."""
    from vortex_guidance.path import PathError, check_waypoints
    pts = [np.asarray(start, dtype=float).reshape(2)] + [
        np.asarray(q, dtype=float) for q in np.asarray(targets, dtype=float).reshape(-1, 2)]
    n = len(pts) - 1
    while len(pts) >= 2:
        try:
            check_waypoints(np.array(pts), lam)
            break
        except PathError as exc:
            if len(pts) == 2:
                return np.zeros((0, 2)), n
            k = exc.index if exc.index is not None else len(pts) - 2
            k = min(max(int(k), 1), len(pts) - 2)     # neither the start nor the last target
            del pts[k]
    return np.array(pts[1:]).reshape(-1, 2), n - (len(pts) - 1)


def out_of_the_way(points, centres, need, margin: float = 0.1) -> np.ndarray:
    """``points`` (m, 2), each moved radially out of every object's ``need`` circle it lies in
    (to ``margin`` beyond it): for waypoints that only set a direction, such as a search leg's
    end."""
    out = np.array(points, dtype=float).reshape(-1, 2)
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    need = np.asarray(need, dtype=float).reshape(-1)
    for _ in range(3):
        for k in range(len(c)):
            d = out - c[k]
            r = np.hypot(d[:, 0], d[:, 1])
            bad = r < need[k]
            if bad.any():
                u = d[bad] / np.maximum(r[bad], 1e-9)[:, None]
                u[r[bad] < 1e-9] = [1.0, 0.0]
                out[bad] = c[k] + (need[k] + margin) * u
    return out


def clear_route(start, targets, lam: float, centres, need) -> tuple[np.ndarray, float]:
    """``targets`` (m, 2) with detour waypoints (:func:`route`) before each one whose straight
    leg passes an object closer than its ``need``, widened until the C3 path through them keeps
    clear too; and the path's least margin [m] (negative: no way found that keeps clear; the
    detours that came closest are returned)."""
    a0 = np.asarray(start, dtype=float)
    tg = np.asarray(targets, dtype=float).reshape(-1, 2)
    c = np.asarray(centres, dtype=float).reshape(-1, 2)
    need = np.asarray(need, dtype=float).reshape(-1)
    best, best_gap = tg, -math.inf
    for margin in (0.25, 0.5, 0.9):
        out, a = [], a0
        for b in tg:
            r = route(a, b, c, need, margin=margin)
            out.extend(r if r is not None else b[None, :])
            a = b
        wps = np.array(out)
        try:
            gap, _ = path_clearance(np.vstack([a0[None, :], wps]), lam, c, need,
                                    required=tg)
        except ValueError:                   # a reversal the path generator refuses
            continue
        if gap > best_gap:
            best, best_gap = wps, gap
        if gap >= -0.02:
            break
    if best_gap == -math.inf and len(c):
        # every list refused (a target nearer than a C3 path can be built to: DP moves
        # there straight): the margin of the straight legs
        legs = np.vstack([a0[None, :], best])
        R = needed(a0, best[-1], c, need)
        for q in tg:
            R = np.minimum(R, np.hypot(*(c - q).T) - 1e-3)
        best_gap = min(float(np.min(segment_distances(p, q, c) - R))
                       for p, q in zip(legs[:-1], legs[1:]))
    return best, best_gap


def inside(xy, centre, radius: float) -> bool:
    """Whether ``xy`` is inside the circle of acceptance of ``centre`` (2,)."""
    return math.hypot(xy[0] - centre[0], xy[1] - centre[1]) <= radius


@dataclass
class SegmentRecord:
    """A segment the planner handed to the path generator: from ``start`` to ``target`` [m], with
    the path's lambda and the commanded speed; ``t_added`` when it was published and
    ``t_reached`` when the vehicle entered the target's circle of acceptance [s] (NaN until)."""

    start: tuple[float, float]
    target: tuple[float, float]
    lam: float
    speed: float
    t_added: float
    t_reached: float = float("nan")

    def row(self) -> list[float]:
        return [*self.start, *self.target, self.lam, self.speed, self.t_added, self.t_reached]


#: Column names of the segment table (/supervisor/segment_table).
SEGMENT_COLUMNS = ("start_x", "start_y", "target_x", "target_y", "lambda", "speed", "t_added",
                   "t_reached")


def next_active(xy, departure, targets, active: int, acceptance: float) -> int:
    """The active target after the vehicle at ``xy`` (2,): the next one becomes active when the
    vehicle enters the circle of acceptance (``acceptance`` [m]) of the active one (thesis sec.
    5.2.1), or has passed it (its projection on the segment to it lies beyond it: a vehicle that
    went by outside the circle, or while the mission manager was down, does not wait for ever).
    ``departure`` (2,) is where the path began, ``targets`` (k, 2) its targets."""
    xy = np.asarray(xy, dtype=float)
    while active < len(targets) - 1:
        a = np.asarray(departure if active == 0 else targets[active - 1], dtype=float)
        b = np.asarray(targets[active], dtype=float)
        ab = b - a
        passed = float((xy - a) @ ab) >= float(ab @ ab)
        if not (inside(xy, b, acceptance) or passed):
            break
        active += 1
    return active


def arrived(xy, targets, active: int, final_acceptance: float) -> bool:
    """Inside the circle of acceptance of the last target, with it active."""
    return active == len(targets) - 1 and inside(xy, targets[-1], final_acceptance)
