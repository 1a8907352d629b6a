"""numpy <-> message conversions of the contract (the only place that knows field layouts).

Conventions: poses in ``odom`` (NED) as eta = [x, y, z, phi, theta, psi] with the orientation of
R(Theta) = R_z(psi) R_y(theta) R_x(phi) (4.4); twists in ``base_link`` (FRD) as
nu = [u, v, w, p, q, r]; quaternions on the wire in ROS order (x, y, z, w). Stamps travel as
integer nanoseconds so that lockstep sim time is exact. The raw CDR fast paths of the hot
topics are in :mod:`.cdr`. Decoders raise :class:`MessageError`
(a ValueError) for anything malformed or non-finite; nodes turn that into a throttled warning.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray, MultiArrayDimension, String
from visualization_msgs.msg import Marker, MarkerArray

from .contract import (CONTROL_MODES, DEFAULT_FRAMES, MAX_POSITION_M, MAX_REFERENCE, MAX_VELOCITY,
                       MODE_REQUESTS, PATH_STATES, RISK_STATES, Frames)

NS = 1_000_000_000


class MessageError(ValueError):
    """A message that breaks the contract: wrong size, wrong frame, NaN or infinity."""


# ----------------------------------------------------------------------------- time
def time_msg(t_ns: int) -> Time:
    """builtin_interfaces/Time of ``t_ns`` nanoseconds."""
    sec, nsec = divmod(int(t_ns), NS)
    return Time(sec=sec, nanosec=nsec)


def stamp_ns(stamp: Time) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


def clock_msg(t_ns: int) -> Clock:
    """rosgraph_msgs/Clock at ``t_ns``."""
    return Clock(clock=time_msg(t_ns))


# ----------------------------------------------------------------------------- attitude
def quaternion_from_euler(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R_z(psi) R_y(theta) R_x(phi) (4.4), with w >= 0."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    w = cr * cp * cy + sr * sp * sy
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    if w < 0.0:
        return -x, -y, -z, -w
    return x, y, z, w


def euler_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """(phi, theta, psi) [rad] of a unit quaternion (x, y, z, w); the inverse of
    :func:`quaternion_from_euler` for |theta| < pi/2. Raises MessageError unless |q| = 1 +- 1e-3."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or abs(n - 1.0) > 1e-3:
        raise MessageError(f"orientation: not a unit quaternion (norm {n:g})")
    x, y, z, w = x / n, y / n, z / n, w / n
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def _finite(values: Sequence[float], what: str) -> None:
    if not all(map(math.isfinite, values)):
        raise MessageError(f"{what}: contains NaN or infinity")


def _bounded(values: Sequence[float], limit: float, what: str, unit: str = "") -> None:
    """MessageError unless every value is finite and within +-limit (the contract's bounds)."""
    for v in values:
        if not -limit <= v <= limit:                   # also False for NaN
            _finite(values, what)
            raise MessageError(f"{what}: {v:g}{unit} is beyond the +-{limit:g}{unit} the "
                               "contract allows")


def _check_odometry(vals: Sequence[float], what: str = "odometry") -> None:
    """The 13 numbers of an odometry (position, quaternion, twist): finite and within bounds."""
    _finite(vals, what)
    _bounded(vals[0:3], MAX_POSITION_M, f"{what}: position", " m")
    _bounded(vals[7:13], MAX_VELOCITY, f"{what}: velocity", "")


# ----------------------------------------------------------------------------- odometry
def odometry_msg(t_ns: int, eta: Sequence[float], nu: Sequence[float], *,
                 frames: Frames = DEFAULT_FRAMES) -> Odometry:
    """nav_msgs/Odometry: pose eta (6,) in odom (NED), twist nu (6,) in base_link (FRD)."""
    x, y, z, phi, theta, psi = (float(v) for v in eta)
    m = Odometry()
    m.header.stamp = time_msg(t_ns)
    m.header.frame_id = frames.world
    m.child_frame_id = frames.body
    p = m.pose.pose.position
    p.x, p.y, p.z = x, y, z
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_euler(phi, theta, psi)
    u, v, w, pr, q, r = (float(a) for a in nu)
    t = m.twist.twist
    t.linear.x, t.linear.y, t.linear.z = u, v, w
    t.angular.x, t.angular.y, t.angular.z = pr, q, r
    return m


@dataclass(frozen=True)
class OdometryState:
    """Decoded odometry: t_ns stamp; eta (6,) [m, rad]; nu (6,) [m/s, rad/s]."""

    t_ns: int
    eta: np.ndarray
    nu: np.ndarray


def odometry_from_msg(m: Odometry, *, frames: Frames = DEFAULT_FRAMES) -> OdometryState:
    """Decode and check an Odometry message (frames, unit quaternion, finite values)."""
    if m.header.frame_id != frames.world or m.child_frame_id != frames.body:
        raise MessageError(f"odometry: frames must be {frames.world}/{frames.body}, got "
                           f"'{m.header.frame_id}'/'{m.child_frame_id}'")
    p, o = m.pose.pose.position, m.pose.pose.orientation
    t = m.twist.twist
    vals = [p.x, p.y, p.z, o.x, o.y, o.z, o.w, t.linear.x, t.linear.y, t.linear.z,
            t.angular.x, t.angular.y, t.angular.z]
    _check_odometry(vals)
    phi, theta, psi = euler_from_quaternion(o.x, o.y, o.z, o.w)
    eta = np.array([p.x, p.y, p.z, phi, theta, psi])
    nu = np.array(vals[7:])
    return OdometryState(stamp_ns(m.header.stamp), eta, nu)


# ----------------------------------------------------------------------------- waypoints, path
def path_msg(t_ns: int, points: np.ndarray, z: float | np.ndarray = 0.0,
             psi: np.ndarray | None = None, *, frames: Frames = DEFAULT_FRAMES) -> Path:
    """nav_msgs/Path in odom of ``points`` (k, 2) [north, east] at depth ``z`` (scalar or (k,)),
    with heading ``psi`` (k,) [rad] as orientation (identity if None)."""
    m = Path()
    m.header.stamp = time_msg(t_ns)
    m.header.frame_id = frames.world
    zs = np.broadcast_to(np.asarray(z, dtype=float), (len(points),))
    poses = []
    for k, (n, e) in enumerate(np.asarray(points, dtype=float).tolist()):
        ps = PoseStamped()
        ps.header = m.header
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = n, e, float(zs[k])
        if psi is not None:
            _, _, qz, qw = quaternion_from_euler(0.0, 0.0, float(psi[k]))
            ps.pose.orientation.z, ps.pose.orientation.w = qz, qw
        else:
            ps.pose.orientation.w = 1.0
        poses.append(ps)
    m.poses = poses
    return m


def waypoints_from_msg(m: Path, *, frames: Frames = DEFAULT_FRAMES) -> tuple[np.ndarray, float]:
    """(waypoints (k, 2) [m], depth z_d [m]) of a waypoint Path; the depth is the last pose's z.

    Raises MessageError for another frame, fewer than 2 waypoints, NaN/inf, or two consecutive
    waypoints closer than 1e-6 m (a segment between them would have no direction).
    """
    if m.header.frame_id != frames.world:
        raise MessageError(f"waypoints: frame must be {frames.world}, got '{m.header.frame_id}'")
    if len(m.poses) < 2:
        raise MessageError(f"waypoints: need at least 2, got {len(m.poses)}")
    xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in m.poses])
    if not np.all(np.isfinite(xyz)):
        k = int(np.argmax(~np.all(np.isfinite(xyz), axis=1)))
        raise MessageError(f"waypoints[{k}]: contains NaN or infinity")
    far = np.abs(xyz) > MAX_POSITION_M
    if np.any(far):
        k = int(np.argmax(far.any(axis=1)))
        raise MessageError(f"waypoints[{k}]: {xyz[k].tolist()} is beyond the "
                           f"+-{MAX_POSITION_M:g} m the contract allows")
    steps = np.linalg.norm(np.diff(xyz[:, :2], axis=0), axis=1)
    if np.any(steps < 1e-6):
        k = int(np.argmax(steps < 1e-6)) + 1
        raise MessageError(f"waypoints[{k}]: duplicate of the waypoint before it")
    return xyz[:, :2].copy(), float(xyz[-1, 2])


# ----------------------------------------------------------------------------- C3 segments
@dataclass(frozen=True)
class PathSegments:
    """The path generator's output: everything that defines the stepwise C3 path.

    generation : int             increments when the path is replaced (not when it grows)
    lam : float                  lambda of sec. 6.1.2 [m]
    depth : float                commanded depth z_d [m]
    waypoints : (n+1, 2)         [north, east] [m]
    coefficients : (n, 8, 2)     (6.1) coefficients, [segment, power of theta, axis]
    """

    generation: int
    lam: float
    depth: float
    waypoints: np.ndarray
    coefficients: np.ndarray


_SEG_HEAD = 3  # generation, lambda, z_d


def segments_msg(seg: PathSegments) -> Float64MultiArray:
    """Float64MultiArray: [generation, lambda, z_d | waypoints (n+1)x2 | coefficients n x 8 x 2].

    The layout has three labelled dimensions giving the section sizes (they are sections of one
    flat vector, not the axes of one array)."""
    n = seg.coefficients.shape[0]
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label="header: generation, lambda, z_d", size=_SEG_HEAD,
                                        stride=_SEG_HEAD),
                    MultiArrayDimension(label="waypoints [north, east]", size=n + 1, stride=2),
                    MultiArrayDimension(label="coefficients [segment][theta^k][axis]", size=n,
                                        stride=16)]
    m.data = ([float(seg.generation), float(seg.lam), float(seg.depth)]
              + np.asarray(seg.waypoints, dtype=float).ravel().tolist()
              + np.asarray(seg.coefficients, dtype=float).ravel().tolist())
    return m


def segments_from_msg(m: Float64MultiArray) -> PathSegments:
    """Inverse of :func:`segments_msg`; a MessageError if the sizes disagree or values are not finite."""
    dims = m.layout.dim
    if len(dims) != 3:
        raise MessageError(f"segments: expected 3 layout dimensions, got {len(dims)}")
    n = int(dims[2].size)
    data = np.asarray(m.data, dtype=float)
    want = _SEG_HEAD + 2 * (n + 1) + 16 * n
    if n < 1 or dims[1].size != n + 1 or data.size != want:
        raise MessageError(f"segments: {data.size} values do not fit {n} segments (want {want})")
    if not np.all(np.isfinite(data)):
        raise MessageError("segments: contains NaN or infinity")
    if np.abs(data).max() > MAX_REFERENCE:
        raise MessageError(f"segments: a value beyond the +-{MAX_REFERENCE:g} the contract allows")
    wp = data[_SEG_HEAD:_SEG_HEAD + 2 * (n + 1)].reshape(n + 1, 2)
    coeffs = data[_SEG_HEAD + 2 * (n + 1):].reshape(n, 8, 2)
    return PathSegments(int(data[0]), float(data[1]), float(data[2]), wp, coeffs)


# ----------------------------------------------------------------------------- guidance reference
#: The entries of /guidance/reference, in order (JointState.name): the guidance's alone, so that
#: any guidance (a team's LOS, a teleop DP, a test publisher) can drive the controller, which
#: takes the vehicle's state from /odometry itself.
#: /guidance/reference's layout: each field of a :class:`Reference` and the entries it fills.
REFERENCE_FIELDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("eta_d", ("x_d", "y_d", "psi_d")), ("eta_d_s", ("x_d_s", "y_d_s", "psi_d_s")),
    ("eta_d_s2", ("x_d_s2", "y_d_s2", "psi_d_s2")), ("v_s", ("v_s",)), ("v_s_s", ("v_s_s",)),
    ("v_s_t", ("v_s_t",)), ("s_dot", ("s_dot",)), ("z_d", ("z_d",)), ("s", ("s",)),
    ("u_d", ("u_d",)), ("omega", ("omega",)))
REFERENCE_NAMES = tuple(n for _, names in REFERENCE_FIELDS for n in names)
#: The odometry the references of older bags carried after those entries (eta then nu):
#: read from a bag (``legacy``), dropped.
REFERENCE_STATE_NAMES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
#: That layout of a recorded reference, in order.
REFERENCE_WITH_STATE_NAMES = REFERENCE_NAMES + REFERENCE_STATE_NAMES
_REF_INDEX = {n: k for k, n in enumerate(REFERENCE_NAMES)}


def check_reference_values(values: Sequence[float]) -> None:
    """MessageError unless the values of a reference are finite and within +-MAX_REFERENCE."""
    _bounded(values, MAX_REFERENCE, "reference")


def reference_msg(t_ns: int, values: Sequence[float], *,
                  frames: Frames = DEFAULT_FRAMES) -> JointState:
    """sensor_msgs/JointState with ``values`` (17,) in the order of :data:`REFERENCE_NAMES` as
    positions."""
    if len(values) != len(REFERENCE_NAMES):
        raise MessageError(f"reference: expected {len(REFERENCE_NAMES)} values, got {len(values)}")
    m = JointState()
    m.header.stamp = time_msg(t_ns)
    m.header.frame_id = frames.world
    m.name = list(REFERENCE_NAMES)
    m.position = [float(v) for v in values]
    return m


def reference_from_msg(m: JointState, *, frames: Frames = DEFAULT_FRAMES,
                       legacy: bool = False) -> tuple[int, np.ndarray]:
    """(t_ns, values (17,)) of a reference message; names must be :data:`REFERENCE_NAMES`,
    the frame the world frame, the values within bounds (:func:`check_reference_values`).

    ``legacy``: also take a reference recorded with the odometry it answered after those
    entries (:data:`REFERENCE_WITH_STATE_NAMES`: older bags); the state is
    dropped."""
    if m.header.frame_id != frames.world:
        raise MessageError(f"reference: frame must be {frames.world}, got '{m.header.frame_id}'")
    names = tuple(m.name)
    n = len(REFERENCE_NAMES)
    if legacy and names == REFERENCE_WITH_STATE_NAMES and len(m.position) == len(names):
        values = np.asarray(m.position[:n], dtype=float)
        check_reference_values(values.tolist())
        return stamp_ns(m.header.stamp), values
    if names != REFERENCE_NAMES or len(m.position) != n:
        raise MessageError("reference: names/positions do not match the contract")
    values = np.asarray(m.position, dtype=float)
    check_reference_values(values.tolist())
    return stamp_ns(m.header.stamp), values


def _pack(fields: tuple[tuple[str, tuple[str, ...]], ...], record: object) -> list[float]:
    """The values of ``record``'s fields in the order of a layout's entries."""
    out: list[float] = []
    for name, names in fields:
        v = getattr(record, name)
        out.extend(np.asarray(v, dtype=float).tolist() if len(names) > 1 else [float(v)])
    return out


def _unpack(fields: tuple[tuple[str, tuple[str, ...]], ...], values: np.ndarray) -> dict:
    """``{field: value}`` of a layout's entries: (n,) arrays for vector fields, floats else."""
    out: dict = {}
    k = 0
    for name, names in fields:
        n = len(names)
        out[name] = values[k:k + n] if n > 1 else float(values[k])
        k += n
    return out


@dataclass(frozen=True)
class Reference:
    """What /guidance/reference carries, by name: the maneuvering reference (6.9) and the
    guidance's depth and progress. Its layout on the wire is :data:`REFERENCE_FIELDS`.

    eta_d, eta_d_s, eta_d_s2 : (3,) ndarray  [x_d, y_d, psi_d] [m, m, rad] and its first and
                                             second derivatives in s
    v_s, v_s_s, v_s_t : float   speed assignment [1/s] and its derivatives in s and t
    s_dot : float               the path variable's rate (6.4) [1/s]
    z_d : float                 commanded depth [m]; s : path variable; u_d : desired speed
                                [m/s]; omega : the update law's term (6.5) [1/s]
    """

    eta_d: np.ndarray
    eta_d_s: np.ndarray
    eta_d_s2: np.ndarray
    v_s: float
    v_s_s: float
    v_s_t: float
    s_dot: float
    z_d: float
    s: float
    u_d: float
    omega: float

    def values(self) -> list[float]:
        """The message's positions, :data:`REFERENCE_NAMES` order."""
        return _pack(REFERENCE_FIELDS, self)

    @classmethod
    def from_values(cls, values: np.ndarray) -> "Reference":
        """The reference of a message's positions (:func:`reference_from_msg`'s values)."""
        return cls(**_unpack(REFERENCE_FIELDS, np.asarray(values, dtype=float)))


def reference_index(name: str) -> int:
    """Position of ``name`` in :data:`REFERENCE_NAMES`."""
    return _REF_INDEX[name]


def reference_pose_msg(t_ns: int, x: float, y: float, z: float, psi: float, *,
                       frames: Frames = DEFAULT_FRAMES) -> PoseStamped:
    """geometry_msgs/PoseStamped of eta_d in odom (NED)."""
    m = PoseStamped()
    m.header.stamp = time_msg(t_ns)
    m.header.frame_id = frames.world
    m.pose.position.x, m.pose.position.y, m.pose.position.z = float(x), float(y), float(z)
    _, _, qz, qw = quaternion_from_euler(0.0, 0.0, float(psi))
    m.pose.orientation.z, m.pose.orientation.w = qz, qw
    return m


# ----------------------------------------------------------------------------- wrench, forces, mode
def wrench_msg(t_ns: int, tau: Sequence[float], *,
               frames: Frames = DEFAULT_FRAMES) -> WrenchStamped:
    """geometry_msgs/WrenchStamped in base_link of tau = [X, Y, Z, K, M, N] [N, N m]."""
    X, Y, Z, K, M, N = (float(v) for v in tau)
    m = WrenchStamped()
    m.header.stamp = time_msg(t_ns)
    m.header.frame_id = frames.body
    f, t = m.wrench.force, m.wrench.torque
    f.x, f.y, f.z = X, Y, Z
    t.x, t.y, t.z = K, M, N
    return m


def wrench_from_msg(m: WrenchStamped, *,
                    frames: Frames = DEFAULT_FRAMES) -> tuple[int, np.ndarray]:
    """(t_ns, tau (6,)) of a body wrench; MessageError for another frame or NaN/inf."""
    if m.header.frame_id != frames.body:
        raise MessageError(f"wrench: frame must be {frames.body}, got '{m.header.frame_id}'")
    f, t = m.wrench.force, m.wrench.torque
    tau = [f.x, f.y, f.z, t.x, t.y, t.z]
    _finite(tau, "wrench")
    return stamp_ns(m.header.stamp), np.array(tau)


def forces_msg(f: Sequence[float]) -> Float64MultiArray:
    """std_msgs/Float64MultiArray of the thruster forces [N] (column order of T)."""
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label="thruster", size=len(f), stride=len(f))]
    m.data = [float(v) for v in f]
    return m


def forces_from_msg(m: Float64MultiArray, count: int) -> np.ndarray:
    """(count,) thruster forces [N]; MessageError for another length or NaN/inf."""
    if len(m.data) != count:
        raise MessageError(f"thruster forces: expected {count} values, got {len(m.data)}")
    f = np.asarray(m.data, dtype=float)
    if not np.all(np.isfinite(f)):
        raise MessageError("thruster forces: contains NaN or infinity")
    return f


def _one_of(value: str, allowed: tuple[str, ...], what: str) -> str:
    if value not in allowed:
        raise MessageError(f"{what}: '{value}' is not one of {', '.join(allowed)}")
    return value


def path_status_msg(status: str) -> String:
    """std_msgs/String of a path state (checked)."""
    return String(data=_one_of(status, PATH_STATES, "path status"))


def path_status_from_msg(m: String) -> str:
    """The path state; MessageError unless it is one of :data:`PATH_STATES`."""
    return _one_of(m.data, PATH_STATES, "path status")


def mode_msg(mode: str) -> String:
    """std_msgs/String of a control mode (checked)."""
    return String(data=_one_of(mode, CONTROL_MODES, "control mode"))


def mode_from_msg(m: String) -> str:
    """The control mode; MessageError unless it is one of :data:`CONTROL_MODES`."""
    return _one_of(m.data, CONTROL_MODES, "control mode")


def mode_request_msg(mode: str) -> String:
    """std_msgs/String of the mission's mode request (MANEUVER or DP, checked)."""
    return String(data=_one_of(mode, MODE_REQUESTS, "mode request"))


def mode_request_from_msg(m: String) -> str:
    """The requested mode; MessageError unless it is one of :data:`MODE_REQUESTS`."""
    return _one_of(m.data, MODE_REQUESTS, "mode request")


def risk_state_msg(state: str) -> String:
    """std_msgs/String of a risk state (checked)."""
    return String(data=_one_of(state, RISK_STATES, "risk state"))


def risk_state_from_msg(m: String) -> str:
    """The risk state; MessageError unless it is one of :data:`RISK_STATES`."""
    return _one_of(m.data, RISK_STATES, "risk state")


def battery_msg(t_ns: int, percent: float, voltage: float) -> BatteryState:
    """sensor_msgs/BatteryState: ``percent`` [%] as percentage 0..1, ``voltage`` [V]."""
    m = BatteryState(voltage=float(voltage), percentage=float(percent) / 100.0, present=True)
    m.header.stamp = time_msg(t_ns)
    return m


def battery_from_msg(m: BatteryState) -> tuple[float | None, float | None]:
    """(state of charge [%], voltage [V]) of a BatteryState, None for what it does not measure
    (NaN) and both None when no battery is ``present``; MessageError for a percentage outside
    0..1 or a negative voltage."""
    if not m.present:
        return None, None
    pct = None if math.isnan(m.percentage) else float(m.percentage)
    v = None if math.isnan(m.voltage) else float(m.voltage)
    if pct is not None and not 0.0 <= pct <= 1.0:
        raise MessageError(f"battery: percentage must be in 0..1, got {pct}")
    if v is not None and not (math.isfinite(v) and v >= 0.0):
        raise MessageError(f"battery: voltage must be finite and >= 0, got {v}")
    return (None if pct is None else 100.0 * pct), v


def leak_msg(leak: bool) -> Bool:
    """std_msgs/Bool of the leak sensor (true: water)."""
    return Bool(data=bool(leak))


#: Longest mission state string accepted [characters].
MISSION_STATE_MAX = 500


#: How a mission state's text says why the mission holds or aborts in that state:
#: ``<path> (holding: <condition>)``, ``<path> (aborting: <reason>)``.
HOLDING, ABORTING_FOR = "holding", "aborting"


def mission_state_text(state: str, hold: str = "", aborting: str = "") -> str:
    """The text of a mission state: the state path, and the health condition the mission holds
    for in it (``EnterGate/FollowPath (holding: odometry_stale)``) or, in an abort, its reason
    (``Aborting/Hold (aborting: EnterGate: timed out after 2 s)``)."""
    if hold:
        return f"{state} ({HOLDING}: {hold})"
    if aborting:
        return f"{state} ({ABORTING_FOR}: {aborting})"
    return str(state)


def mission_state_parts(text: str) -> tuple[str, str, str]:
    """(state path, health condition held for, abort reason; "" when none) of a mission state's
    text (:func:`mission_state_text`; a state path has no blank, MissionFailed's reason is its
    own)."""
    state, sep, note = text.partition(" (")
    if not sep or not text.endswith(")") or state.startswith("Mission"):
        return text, "", ""
    kind, _, what = note[:-1].partition(": ")
    if kind == HOLDING:
        return state, what, ""
    if kind == ABORTING_FOR:
        return state, "", what
    return text, "", ""


def mission_state_msg(text: str, hold: str = "", aborting: str = "") -> String:
    """std_msgs/String of the mission state (:func:`mission_state_text`)."""
    return String(data=mission_state_text(text, hold, aborting)[:MISSION_STATE_MAX])


def mission_state_from_msg(m: String) -> str:
    """The mission state path; MessageError if it is empty or absurdly long."""
    if not m.data or len(m.data) > MISSION_STATE_MAX:
        raise MessageError(f"mission state: expected 1..{MISSION_STATE_MAX} characters, "
                           f"got {len(m.data)}")
    return m.data


def setpoint_msg(t_ns: int, x: float, y: float, psi: float, z: float, *,
                 frames: Frames = DEFAULT_FRAMES) -> PoseStamped:
    """geometry_msgs/PoseStamped in odom of a DP setpoint [m, m, rad] at depth z [m]."""
    return reference_pose_msg(t_ns, x, y, z, psi, frames=frames)


def setpoint_from_msg(m: PoseStamped, *,
                      frames: Frames = DEFAULT_FRAMES) -> tuple[float, float, float, float]:
    """(x, y, psi, z) of a DP setpoint; MessageError for another frame, NaN/inf, a quaternion
    that is not a unit yaw rotation, or a negative depth."""
    if m.header.frame_id != frames.world:
        raise MessageError(f"DP setpoint: frame must be {frames.world}, got '{m.header.frame_id}'")
    p, q = m.pose.position, m.pose.orientation
    vals = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    _finite(vals, "DP setpoint")
    if abs(q.x) > 1e-6 or abs(q.y) > 1e-6 or abs(q.z * q.z + q.w * q.w - 1.0) > 1e-6:
        raise MessageError("DP setpoint: orientation must be a unit rotation about z (a heading)")
    if p.z < 0.0:
        raise MessageError(f"DP setpoint: depth must be >= 0 (NED, down), got {p.z}")
    return p.x, p.y, 2.0 * math.atan2(q.z, q.w), p.z


#: Fastest commanded speed accepted [m/s].
SPEED_MAX = 10.0


def speed_msg(u: float) -> Float64:
    return Float64(data=float(u))


def speed_from_msg(m: Float64) -> float:
    """The commanded speed [m/s]; MessageError unless finite and in [0, SPEED_MAX]."""
    if not (math.isfinite(m.data) and 0.0 <= m.data <= SPEED_MAX):
        raise MessageError(f"speed: expected a number in [0, {SPEED_MAX:g}] m/s, got {m.data!r}")
    return float(m.data)


def table_msg(rows: Sequence[Sequence[float]], columns: Sequence[str]) -> Float64MultiArray:
    """A table as std_msgs/Float64MultiArray: dims "rows" and "columns" (the columns' names,
    comma-separated, as the second dimension's label), row-major."""
    m = Float64MultiArray()
    n, k = len(rows), len(columns)
    m.layout.dim = [MultiArrayDimension(label="rows", size=n, stride=n * k),
                    MultiArrayDimension(label=",".join(columns), size=k, stride=k)]
    m.data = [float(v) for r in rows for v in r]
    return m


def table_from_msg(m: Float64MultiArray, columns: Sequence[str]) -> np.ndarray:
    """(n, k) rows of a :func:`table_msg`; MessageError if the layout is not that table's."""
    dims = m.layout.dim
    if len(dims) != 2 or dims[1].label != ",".join(columns) or dims[1].size != len(columns):
        raise MessageError(f"table: expected columns {', '.join(columns)}")
    n = dims[0].size
    if len(m.data) != n * len(columns):
        raise MessageError(f"table: {len(m.data)} values for {n} rows of {len(columns)}")
    return np.array(m.data, dtype=float).reshape(n, len(columns))


#: Names of the /control/state entries, in order.
#: /control/state's layout: each field of a :class:`ControlState` and the entries it fills.
CONTROL_STATE_FIELDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("z1", ("z1_x", "z1_y", "z1_psi")), ("z2", ("z2_u", "z2_v", "z2_r")),
    ("xi", ("xi_x", "xi_y", "xi_psi")), ("zd", ("z_d", "z_d_dot", "z_d_ddot")))
CONTROL_STATE_NAMES = tuple(n for _, names in CONTROL_STATE_FIELDS for n in names)


@dataclass(frozen=True)
class ControlState:
    """What /control/state carries, by name: the backstepping errors z1 (6.15), z2 (6.17), the
    integral xi (6.21), each (3,) over surge, sway, yaw, and the depth reference model's
    (z_d, z_d_dot, z_d_ddot) [m, m/s, m/s^2]. Layout: :data:`CONTROL_STATE_FIELDS`."""

    z1: np.ndarray
    z2: np.ndarray
    xi: np.ndarray
    zd: np.ndarray

    def values(self) -> list[float]:
        """The message's positions, :data:`CONTROL_STATE_NAMES` order."""
        return _pack(CONTROL_STATE_FIELDS, self)

    @classmethod
    def from_values(cls, values: np.ndarray) -> "ControlState":
        return cls(**_unpack(CONTROL_STATE_FIELDS, np.asarray(values, dtype=float)))


def control_state_msg(t_ns: int, values: Sequence[float]) -> JointState:
    """sensor_msgs/JointState of the controller internals, :data:`CONTROL_STATE_NAMES` order."""
    if len(values) != len(CONTROL_STATE_NAMES):
        raise MessageError(f"control state: expected {len(CONTROL_STATE_NAMES)} values, "
                           f"got {len(values)}")
    m = JointState()
    m.header.stamp = time_msg(t_ns)
    m.name = list(CONTROL_STATE_NAMES)
    m.position = [float(v) for v in values]
    return m


# ----------------------------------------------------------------------------- perception
def pose_array_msg(t_ns: int, poses: np.ndarray, *,
                   frames: Frames = DEFAULT_FRAMES) -> PoseArray:
    """geometry_msgs/PoseArray in odom of ``poses`` (n, 4) [x, y, z, yaw] [m, rad]; the
    orientation of each is the pure yaw quaternion."""
    m = PoseArray()
    m.header.stamp = time_msg(t_ns)
    m.header.frame_id = frames.world
    out = []
    for x, y, z, psi in np.asarray(poses, dtype=float).reshape(-1, 4).tolist():
        p = Pose()
        p.position.x, p.position.y, p.position.z = x, y, z
        _, _, qz, qw = quaternion_from_euler(0.0, 0.0, psi)
        p.orientation.z, p.orientation.w = qz, qw
        out.append(p)
    m.poses = out
    return m


def pose_array_from_msg(m: PoseArray, *,
                        frames: Frames = DEFAULT_FRAMES) -> tuple[int, np.ndarray]:
    """(t_ns, poses (n, 4) [x, y, z, yaw]) of a PoseArray in odom; MessageError for another
    frame, NaN/inf, or an orientation that is not a pure yaw (|q_x|, |q_y| > 1e-6)."""
    if m.header.frame_id != frames.world:
        raise MessageError(f"poses: frame must be {frames.world}, got '{m.header.frame_id}'")
    rows = []
    for k, p in enumerate(m.poses):
        o = p.orientation
        vals = [p.position.x, p.position.y, p.position.z, o.x, o.y, o.z, o.w]
        _finite(vals, f"poses[{k}]")
        if abs(o.x) > 1e-6 or abs(o.y) > 1e-6:
            raise MessageError(f"poses[{k}]: orientation is not a pure yaw")
        _, _, psi = euler_from_quaternion(o.x, o.y, o.z, o.w)
        rows.append((p.position.x, p.position.y, p.position.z, psi))
    return stamp_ns(m.header.stamp), np.array(rows, dtype=float).reshape(-1, 4)


#: The entries of a /perception/pinger bearing (JointState.name): the unit vector in base_link
#: and the frequency of the pinger it is of.
BEARING_NAMES = ("x", "y", "z", "frequency_hz")


def bearing_msg(t_ns: int, v: Sequence[float], frequency_hz: float, *,
                frames: Frames = DEFAULT_FRAMES) -> JointState:
    """sensor_msgs/JointState in base_link (FRD): the unit vector ``v`` (3,) towards the pinger
    and the pinger's frequency [Hz] (:data:`BEARING_NAMES`): a bearing says whose it is."""
    m = JointState()
    m.header.stamp = time_msg(t_ns)
    m.header.frame_id = frames.body
    m.name = list(BEARING_NAMES)
    m.position = [*(float(a) for a in v), float(frequency_hz)]
    return m


def bearing_from_msg(m, *, frames: Frames = DEFAULT_FRAMES
                     ) -> tuple[int, np.ndarray, float | None]:
    """(t_ns, unit vector (3,) in base_link, frequency [Hz]) of a bearing; a bag's older
    geometry_msgs/Vector3Stamped bearing gives the frequency None (it did not say). MessageError
    for another frame, other entries, NaN/inf, a norm other than 1 (+- 1e-6) or a frequency
    that is not > 0."""
    if m.header.frame_id != frames.body:
        raise MessageError(f"pinger bearing: frame must be {frames.body}, "
                           f"got '{m.header.frame_id}'")
    if isinstance(m, Vector3Stamped):
        v, f = [m.vector.x, m.vector.y, m.vector.z], None
    else:
        if tuple(m.name) != BEARING_NAMES or len(m.position) != len(BEARING_NAMES):
            raise MessageError(f"pinger bearing: expected the entries {list(BEARING_NAMES)}, "
                               f"got {list(m.name)}")
        v, f = list(m.position[:3]), float(m.position[3])
        _finite([f], "pinger frequency")
        if f <= 0.0:
            raise MessageError(f"pinger bearing: frequency must be > 0 Hz, got {f:g}")
    _finite(v, "pinger bearing")
    n = math.sqrt(sum(a * a for a in v))
    if abs(n - 1.0) > 1e-6:
        raise MessageError(f"pinger bearing: not a unit vector (norm {n:g})")
    return stamp_ns(m.header.stamp), np.array(v), f


def frequency_msg(f_hz: float) -> Float64:
    """std_msgs/Float64 of a pinger frequency [Hz]."""
    return Float64(data=float(f_hz))


def frequency_from_msg(m: Float64) -> float:
    """The frequency [Hz]; MessageError unless finite and > 0."""
    f = float(m.data)
    if not math.isfinite(f) or f <= 0.0:
        raise MessageError(f"pinger frequency: must be a finite number > 0, got {f!r}")
    return f


def _axis_quaternion(axis: Sequence[float]) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the shortest rotation taking the z axis to the unit vector ``axis``."""
    ax, ay, az = (float(a) for a in axis)
    w = 1.0 + az
    if w < 1e-9:                          # axis = -z: half a turn about x
        return 1.0, 0.0, 0.0, 0.0
    x, y, z = -ay, ax, 0.0                # z_hat x axis
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return x / n, y / n, z / n, w / n


_MARKER_TYPES = {"box": Marker.CUBE, "cylinder": Marker.CYLINDER, "sphere": Marker.SPHERE,
                 "line_strip": Marker.LINE_STRIP}


def marker_array_msg(items, t_ns: int = 0, *, frames: Frames = DEFAULT_FRAMES) -> MarkerArray:
    """visualization_msgs/MarkerArray in odom of display items (each with ``shape`` "box",
    "cylinder", "sphere" or "line_strip", ``ns``, ``position`` (3,), ``axis`` (3,) (a cylinder's
    axis; a box's x axis, horizontal), ``scale`` (3,), ``color`` RGBA and, for a line strip,
    ``points`` (k, 3)): :class:`vortex_sim.world.DisplayItem`. Ids count up per namespace."""
    from geometry_msgs.msg import Point
    from std_msgs.msg import ColorRGBA
    out = []
    ids: dict[str, int] = {}
    for it in items:
        mk = Marker()
        mk.header.stamp = time_msg(t_ns)
        mk.header.frame_id = frames.world
        mk.ns = it.ns
        mk.id = ids.get(it.ns, 0)
        ids[it.ns] = mk.id + 1
        mk.type = _MARKER_TYPES[it.shape]
        mk.action = Marker.ADD
        px, py, pz = (float(a) for a in it.position)
        mk.pose.position.x, mk.pose.position.y, mk.pose.position.z = px, py, pz
        if it.shape == "cylinder":
            q = _axis_quaternion(it.axis)
        elif it.shape == "box":
            q = quaternion_from_euler(0.0, 0.0, math.atan2(float(it.axis[1]), float(it.axis[0])))
        else:
            q = (0.0, 0.0, 0.0, 1.0)
        o = mk.pose.orientation
        o.x, o.y, o.z, o.w = q
        mk.scale.x, mk.scale.y, mk.scale.z = (float(a) for a in it.scale)
        r, g, b, a = (float(c) for c in it.color)
        mk.color = ColorRGBA(r=r, g=g, b=b, a=a)
        if it.shape == "line_strip":
            mk.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in it.points]
        out.append(mk)
    return MarkerArray(markers=out)


def world_model_msg(t_ns: int, model, *, frames: Frames = DEFAULT_FRAMES) -> MarkerArray:
    """visualization_msgs/MarkerArray of a :class:`vortex_supervisor.world_model.WorldModel`:
    one SPHERE per track in odom (ns = class, id = track id), 4 sigma across, opaque when
    confirmed (alpha 1.0), faint while tentative (0.3); ``text`` = "confirmed N" or
    "tentative N" (N: its detections)."""
    from std_msgs.msg import ColorRGBA
    out = []
    for cls, tracks in model.tracks.items():
        for tr in tracks:
            mk = Marker()
            mk.header.stamp = time_msg(t_ns)
            mk.header.frame_id = frames.world
            mk.ns, mk.id = cls, int(tr.id)
            mk.type, mk.action = Marker.SPHERE, Marker.ADD
            mk.pose.position.x, mk.pose.position.y, mk.pose.position.z = \
                float(tr.x), float(tr.y), float(tr.z)
            mk.pose.orientation.w = 1.0
            d = 4.0 * math.sqrt(max(tr.variance(), 0.0))
            mk.scale.x = mk.scale.y = mk.scale.z = max(d, 0.05)
            mk.color = ColorRGBA(r=0.2, g=0.8, b=0.3, a=1.0 if tr.confirmed else 0.3)
            mk.text = f"{'confirmed' if tr.confirmed else 'tentative'} {tr.hits}"
            out.append(mk)
    return MarkerArray(markers=out)


def world_model_from_msg(m: MarkerArray) -> list[tuple[str, int, np.ndarray, float, bool]]:
    """[(class, track id, position (3,) [m], sigma [m], confirmed)] of a world-model message."""
    out = []
    for mk in m.markers:
        p = mk.pose.position
        out.append((mk.ns, int(mk.id), np.array([p.x, p.y, p.z]), float(mk.scale.x) / 4.0,
                    mk.text.startswith("confirmed")))
    return out


# ----------------------------------------------------------------------------- thruster health
#: Levels of a thruster's status on /thrusters/health: healthy, derated, failed.
HEALTH_LEVELS = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)


def _health_level(factor: float) -> bytes:
    return HEALTH_LEVELS[0 if factor == 1.0 else 2 if factor == 0.0 else 1]


def health_msg(t_ns: int, source: str, factors: Sequence[float],
               reasons: Sequence[str] | None = None) -> DiagnosticArray:
    """diagnostic_msgs/DiagnosticArray of one source's full report on the thrusters: status j is
    ``<source>: thruster j``, hardware_id ``thruster j``, level OK (factor 1), WARN (derated,
    0 < factor < 1: its force bounds scaled) or ERROR (failed, 0), value ``factor``; ``reasons``
    (one per thruster, may be empty) become the messages."""
    if not source or ":" in source:
        raise MessageError(f"thruster health: source must be a name without ':', got {source!r}")
    m = DiagnosticArray()
    m.header.stamp = time_msg(t_ns)
    for j, h in enumerate(factors):
        h = float(h)
        if not 0.0 <= h <= 1.0:
            raise MessageError(f"thruster health: factor of thruster {j} must be in [0, 1], "
                               f"got {h}")
        why = reasons[j] if reasons is not None and reasons[j] else (
            "ok" if h == 1.0 else "failed" if h == 0.0 else f"derated to {100 * h:.0f} %")
        m.status.append(DiagnosticStatus(level=_health_level(h), name=f"{source}: thruster {j}",
                                         message=why, hardware_id=f"thruster {j}",
                                         values=[KeyValue(key="factor", value=repr(h))]))
    return m


def health_from_msg(m: DiagnosticArray, count: int) -> tuple[str, int, np.ndarray]:
    """(source, stamp [ns], (count,) factors) of a /thrusters/health report; MessageError
    unless it has one status per thruster 0..count-1 of a single source, each with a factor in
    [0, 1] that agrees with its level."""
    if len(m.status) != count:
        raise MessageError(f"thruster health: expected {count} statuses (one per thruster), "
                           f"got {len(m.status)}")
    source = None
    factors = np.full(count, np.nan)
    for st in m.status:
        src, sep, what = st.name.rpartition(": thruster ")
        if not sep or not src or not what.isdigit():
            raise MessageError(f"thruster health: status name '{st.name}' is not "
                               f"'<source>: thruster <j>'")
        if source is not None and src != source:
            raise MessageError(f"thruster health: one report mixes sources '{source}' and "
                               f"'{src}'")
        source, j = src, int(what)
        if not 0 <= j < count or not math.isnan(factors[j]):
            raise MessageError(f"thruster health: thruster {j} out of range or given twice")
        vals = {kv.key: kv.value for kv in st.values}
        try:
            h = float(vals["factor"])
        except (KeyError, ValueError):
            raise MessageError(f"thruster health: status '{st.name}' has no numeric "
                               f"'factor'") from None
        if not 0.0 <= h <= 1.0:
            raise MessageError(f"thruster health: factor of thruster {j} must be in [0, 1], "
                               f"got {vals['factor']}")
        if st.level != _health_level(h):
            raise MessageError(f"thruster health: thruster {j}: level {st.level!r} does not "
                               f"match factor {h} (OK = 1, ERROR = 0, WARN between)")
        factors[j] = h
    return str(source), stamp_ns(m.header.stamp), factors


# ----------------------------------------------------------------------------- node diagnostics
#: Levels of a node's status on /diagnostics (diagnostic_msgs/DiagnosticStatus).
DIAG_OK, DIAG_WARN, DIAG_ERROR = 0, 1, 2
DIAG_LEVEL_NAMES = {DIAG_OK: "OK", DIAG_WARN: "WARN", DIAG_ERROR: "ERROR"}


def node_status_msg(t_ns: int, name: str, level: int, message: str,
                    values: Sequence[tuple[str, str]]) -> DiagnosticArray:
    """diagnostic_msgs/DiagnosticArray with one status: a node's health (``name`` its full
    name, ``level`` one of DIAG_OK/WARN/ERROR, ``message`` the reason, ``values`` key/value
    pairs)."""
    if level not in DIAG_LEVEL_NAMES:
        raise MessageError(f"node status: level {level!r} is not OK, WARN or ERROR")
    m = DiagnosticArray()
    m.header.stamp = time_msg(t_ns)
    st = DiagnosticStatus()
    st.level = bytes([level])
    st.name = name
    st.message = message
    st.hardware_id = "vortex_autonomy"
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values]
    m.status = [st]
    return m


def node_status_from_msg(m: DiagnosticArray) -> list[tuple[str, int, str, dict[str, str]]]:
    """(name, level, message, values) of every status of a /diagnostics message."""
    out = []
    for st in m.status:
        level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
        out.append((st.name, level, st.message, {kv.key: kv.value for kv in st.values}))
    return out
