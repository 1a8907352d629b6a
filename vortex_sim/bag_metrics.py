"""Time series and summary metrics of a recorded run, read back from its MCAP bag (no ROS graph).

The same metrics as the in-process loop (:func:`vortex_sim.closed_loop.path_metrics`), so the
three ways of running the stack can be compared number for number.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Iterator, NamedTuple

import numpy as np
from rclpy.serialization import deserialize_message

from vortex_common.angles import wrap_to_pi
from vortex_control.vehicle import VehicleParams, load_vehicle
from vortex_guidance.path import StepwisePath
from vortex_msgs_py import contract as C
from vortex_msgs_py.bag import file_messages
from vortex_msgs_py.cdr import odometry_from_cdr, reference_from_cdr
from vortex_msgs_py.convert import (CONTROL_STATE_NAMES, MessageError, forces_from_msg,
                                    mission_state_parts, mode_from_msg, reference_index,
                                    segments_from_msg)

from .closed_loop import build_path, path_frame_errors, path_metrics

_S, _XD, _XDS = reference_index("s"), reference_index("x_d"), reference_index("x_d_s")
_ZD_MODEL = CONTROL_STATE_NAMES.index("z_d")


class _Message(NamedTuple):
    """What the readers below take of an mcap message: its log time [ns] and CDR bytes."""

    log_time: int
    data: bytes


class BagDataError(ValueError):
    """The bag lacks what the metrics need (a topic, any common stamps) or is unreadable."""


def _bag_messages(path: str | os.PathLike[str],
                  topics: set[str] | None = None) -> Iterator[tuple[str, Any]]:
    """(contract name, mcap message) of every message of ``path`` on ``topics`` (contract names,
    recorded under any namespace; None: all), in log-time order. What the file or the mcap
    reader raises becomes a one-line :class:`BagDataError` naming the file (what the caller
    does with a message is its own)."""
    wanted = None if topics is None else C.AnyNamespace(topics)
    try:
        with open(path, "rb") as fh:
            for topic, _type, t, data in file_messages(fh, wanted):
                yield C.key_of(topic), _Message(t, data)
    except OSError as exc:
        raise BagDataError(f"{path}: cannot read ({exc.strerror})") from None
    except Exception as exc:  # noqa: BLE001 - the mcap reader raises assorted types
        if isinstance(exc, ValueError):
            raise BagDataError(f"{path}: {exc}") from None
        raise BagDataError(f"{path}: not a readable MCAP file ({type(exc).__name__}: {exc})") from None


@dataclass
class RunSeries:
    """A recorded run as arrays (row k: odometry k and the reference/controller state answering it).

    t (N,) [s]; eta (N, 6); nu (N, 6); ref (N, 17) /guidance/reference values; z_d (N,) depth
    reference-model output [m]; forces (M, m) thruster commands in publication order [N];
    forces_t (M,) their log times [s]; modes [(t [s], mode)]; path : the C3 path of the last
    /guidance/segments, built as far as the path variable got (a run of 3 s on a list of
    10,000 waypoints needs two segments, not 20 s of building); waypoints (n+1, 2) : all of
    them; counts per topic.
    """

    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    ref: np.ndarray
    z_d: np.ndarray
    forces: np.ndarray
    modes: list[tuple[float, str]]
    path: StepwisePath
    counts: dict[str, int] = field(default_factory=dict)
    forces_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    waypoints: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.waypoints is None:
            self.waypoints = self.path.waypoints

    @property
    def t_finish(self) -> float | None:
        """When the path variable reached the end of the path [s] (None if it did not)."""
        done = np.nonzero(self.ref[:, _S] >= len(self.waypoints) - 1 - 1e-9)[0]
        return float(self.t[done[0]]) if done.size else None


#: The supervisor's mission state (std_msgs/String, latched); not in the contract until the
#: supervisor lands, so known here by name.
MISSION_STATE_TOPIC = "/supervisor/mission_state"


@dataclass
class BagTopics:
    """What a bag holds of the contract topics, per topic, whatever is missing.

    odom {stamp ns: (eta (6,), nu (6,))}; ref {stamp ns: (17,) /guidance/reference values};
    state {stamp ns: /control/state positions}; wrench [(stamp ns, tau (6,))]; forces (M, m)
    [N] with forces_t (M,) log times [s]; modes, mission, status [(log time s, value)];
    segments : the last /guidance/segments (None if absent); waypoints (k, 2) of the last
    /guidance/waypoints (None if absent); counts per topic (all topics of the bag).
    """

    odom: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    ref: dict[int, np.ndarray] = field(default_factory=dict)
    state: dict[int, np.ndarray] = field(default_factory=dict)
    wrench: list[tuple[int, np.ndarray]] = field(default_factory=list)
    forces: list[np.ndarray] = field(default_factory=list)
    forces_t: list[float] = field(default_factory=list)
    modes: list[tuple[float, str]] = field(default_factory=list)
    mission: list[tuple[float, str]] = field(default_factory=list)
    status: list[tuple[float, str]] = field(default_factory=list)
    segments: object = None
    waypoints: np.ndarray | None = None
    counts: dict[str, int] = field(default_factory=dict)


def read_topics(path: str | os.PathLike[str], thrusters: int | None = None) -> BagTopics:
    """Read every contract topic (and the mission state) ``path`` (MCAP) has; missing ones stay
    empty; a message the nodes would refuse is left out (counted as ``rejected``): also thruster
    forces of another length than ``thrusters`` (default: the vehicle's, config/vehicle.yaml),
    which another node may have published. A file that is not a readable MCAP bag is a
    :class:`BagDataError`."""
    b = BagTopics()
    count = thrusters if thrusters is not None else load_vehicle().thrusters.count
    for topic, msg in _bag_messages(path):
        b.counts[topic] = b.counts.get(topic, 0) + 1
        try:
            _take(b, topic, msg, count)
        except MessageError:
            # what the nodes refused (a recorded fault, another publisher's bad input)
            # is left out of the series, as the nodes left it out of the run
            b.counts["rejected"] = b.counts.get("rejected", 0) + 1
    return b


def _take(b: BagTopics, topic: str, msg, thrusters: int) -> None:
    """File one recorded message into ``b``; MessageError for a message the nodes refuse."""
    from std_msgs.msg import String

    from vortex_msgs_py.cdr import wrench_from_cdr
    from vortex_msgs_py.convert import path_status_from_msg, waypoints_from_msg
    if topic == C.ODOMETRY.name:
        o = odometry_from_cdr(msg.data)
        b.odom[o.t_ns] = (o.eta, o.nu)
    elif topic == C.REFERENCE.name:
        t_ns, v = reference_from_cdr(msg.data, legacy=True)   # (older bags: no state in it)
        b.ref[t_ns] = v
    elif topic == C.CONTROL_STATE.name:
        m = deserialize_message(msg.data, C.CONTROL_STATE.msg_type)
        b.state[m.header.stamp.sec * 10**9 + m.header.stamp.nanosec] = np.array(m.position)
    elif topic == C.WRENCH.name:
        b.wrench.append(wrench_from_cdr(msg.data))
    elif topic == C.FORCES.name:
        m = deserialize_message(msg.data, C.FORCES.msg_type)
        b.forces.append(forces_from_msg(m, thrusters))
        b.forces_t.append(msg.log_time / 1e9)
    elif topic == C.CONTROL_MODE.name:
        b.modes.append((msg.log_time / 1e9,
                        mode_from_msg(deserialize_message(msg.data, C.CONTROL_MODE.msg_type))))
    elif topic == C.PATH_STATUS.name:
        b.status.append((msg.log_time / 1e9, path_status_from_msg(
            deserialize_message(msg.data, C.PATH_STATUS.msg_type))))
    elif topic == MISSION_STATE_TOPIC:
        b.mission.append((msg.log_time / 1e9, deserialize_message(msg.data, String).data))
    elif topic == C.SEGMENTS.name:
        b.segments = segments_from_msg(deserialize_message(msg.data, C.SEGMENTS.msg_type))
    elif topic == C.WAYPOINTS.name:
        b.waypoints = waypoints_from_msg(
            deserialize_message(msg.data, C.WAYPOINTS.msg_type))[0]


def read_run(path: str | os.PathLike[str], topics: BagTopics | None = None) -> RunSeries:
    """The run recorded in ``path`` (MCAP) as arrays; needs odometry, reference and segments
    (a :class:`BagDataError` names what is missing). ``topics``: what :func:`read_topics` read."""
    b = topics if topics is not None else read_topics(path)
    for name, data in ((C.ODOMETRY.name, b.odom), (C.REFERENCE.name, b.ref),
                       (C.SEGMENTS.name, b.segments)):
        if not data:
            raise BagDataError(f"{path}: no {name} messages")
    stamps = sorted(set(b.odom) & set(b.ref))
    if not stamps:
        raise BagDataError(f"{path}: no odometry and reference with the same stamp")
    eta = np.array([b.odom[k][0] for k in stamps])
    nu = np.array([b.odom[k][1] for k in stamps])
    zd = np.array([b.state[k][_ZD_MODEL] if k in b.state else np.nan for k in stamps])
    n_thr = len(b.forces[-1]) if b.forces else 8
    refs = np.array([b.ref[k] for k in stamps])
    # the segments up to the one the path variable reached (and the next, for the plots)
    wp = b.segments.waypoints
    reached = min(len(wp) - 1, int(np.ceil(refs[:, _S].max())) + 1)
    return RunSeries(t=np.array(stamps) / 1e9, eta=eta, nu=nu, ref=refs, z_d=zd,
                     forces=np.array(b.forces).reshape(-1, n_thr), modes=b.modes,
                     path=build_path(wp[:reached + 1], b.segments.lam), counts=b.counts,
                     forces_t=np.array(b.forces_t), waypoints=wp)


def read_odometry(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t (N,) [s], eta (N, 6), nu (N, 6)) of the /odometry of a bag, one row per stamp (a resent
    first step once), in stamp order."""
    odom: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for _topic, msg in _bag_messages(path, {C.ODOMETRY.name}):
        try:
            o = odometry_from_cdr(msg.data)
        except MessageError:
            continue                  # (what the nodes refused is not the vehicle's track)
        odom[o.t_ns] = (o.eta, o.nu)
    if not odom:
        raise BagDataError(f"{path}: no {C.ODOMETRY.name} messages")
    stamps = sorted(odom)
    return (np.array(stamps) / 1e9, np.array([odom[k][0] for k in stamps]),
            np.array([odom[k][1] for k in stamps]))


def read_detections(path: str | os.PathLike[str]) -> list[tuple[float, np.ndarray]]:
    """(t [s], (k, 4) rows of :func:`~vortex_msgs_py.convert.pose_array_from_msg`) of every
    /perception/obstacles message of a bag."""
    from vortex_msgs_py.convert import pose_array_from_msg
    out = []
    for _topic, msg in _bag_messages(path, {C.PERCEPTION_OBSTACLES.name}):
        t_ns, rows = pose_array_from_msg(deserialize_message(msg.data,
                                                            C.PERCEPTION_OBSTACLES.msg_type))
        out.append((t_ns / 1e9, rows))
    return out


def read_track(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """(t (N,) [s], eta (N, 6)) of the /odometry of a bag (see :func:`read_odometry`)."""
    t, eta, _ = read_odometry(path)
    return t, eta


@dataclass
class MissionRun:
    """The supervisor's side of a recorded mission: (log time [s], value) of every message of
    /supervisor/mission_state, /supervisor/risk_state and /supervisor/control_mode, in order;
    ``states`` the state paths, ``holds`` the health condition each held for and ``aborting``
    the abort's reason in each ("" none; :func:`~vortex_msgs_py.convert.mission_state_text`)."""

    states: list[tuple[float, str]]
    risk: list[tuple[float, str]]
    modes: list[tuple[float, str]]
    holds: list[tuple[float, str]] = field(default_factory=list)
    aborting: list[tuple[float, str]] = field(default_factory=list)

    @property
    def outcome(self) -> str:
        """The last mission state ('' if none was recorded)."""
        return self.states[-1][1] if self.states else ""

    @property
    def complete(self) -> bool:
        return self.outcome == "MissionComplete"

    def first(self, state: str) -> float | None:
        """When ``state`` was first entered [s] (None: never)."""
        return next((t for t, s in self.states if s == state), None)

    def task_windows(self, names) -> list[tuple[float, float]]:
        """(start, end) of each stay of the mission in one of the tasks ``names`` (its states
        ``<task>/<command>``) [s]; end inf while it lasted to the end."""
        names = set(names)
        out, start = [], None
        for t, s in self.states:
            inside = s.split("/", 1)[0] in names and "/" in s
            if inside and start is None:
                start = t
            elif not inside and start is not None:
                out.append((start, t))
                start = None
        if start is not None:
            out.append((start, float("inf")))
        return out

    def risk_windows(self) -> list[tuple[float, float]]:
        """(start, end) of each RiskHandling [s] (end inf while it lasted to the end)."""
        out, start = [], None
        for t, s in self.risk:
            if s == C.RISK_HANDLING and start is None:
                start = t
            elif s == C.RISK_NORMAL and start is not None:
                out.append((start, t))
                start = None
        if start is not None:
            out.append((start, float("inf")))
        return out


def read_mission(path: str | os.PathLike[str]) -> MissionRun:
    """The supervisor topics of a bag (every message, in log-time order)."""
    wanted = {C.MISSION_STATE.name: [], C.RISK_STATE.name: [], C.CONTROL_MODE.name: []}
    for key, msg in _bag_messages(path, set(wanted)):
        m = deserialize_message(msg.data, C.TOPICS_BY_NAME[key].msg_type)
        wanted[key].append((msg.log_time / 1e9, m.data))
    texts = [(t, mission_state_parts(s)) for t, s in wanted[C.MISSION_STATE.name]]
    return MissionRun(states=[(t, p[0]) for t, p in texts], risk=wanted[C.RISK_STATE.name],
                      modes=wanted[C.CONTROL_MODE.name], holds=[(t, p[1]) for t, p in texts],
                      aborting=[(t, p[2]) for t, p in texts])


def bag_metrics(run: RunSeries, vehicle: VehicleParams | None = None) -> dict[str, float]:
    """The summary metrics of :func:`vortex_sim.closed_loop.path_metrics` for a recorded run."""
    vehicle = vehicle or load_vehicle()
    th = vehicle.thrusters
    along, cross, heading = path_errors(run)
    f = run.forces if run.forces.size else np.zeros((1, th.count))
    z_d = np.where(np.isfinite(run.z_d), run.z_d, run.ref[:, reference_index("z_d")])
    f_t = run.forces_t if run.forces.size else run.t[:1]
    return path_metrics(run.t, run.eta, along, cross, heading, z_d, run.t_finish, run.path,
                        run.waypoints[-1], forces=f, f_min=th.f_min, f_max=th.f_max,
                        nu=run.nu, u_d=run.ref[:, reference_index("u_d")], forces_t=f_t)


def path_errors(run: RunSeries) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(along, cross, heading error) of a recorded run [m, m, rad], as in the in-process loop."""
    eta_d = run.ref[:, _XD:_XD + 3]
    along, cross = path_frame_errors(eta_d[:, :2], run.ref[:, _XDS:_XDS + 2], run.eta[:, :2])
    return along, cross, wrap_to_pi(run.eta[:, 5] - eta_d[:, 2])


def bag_figure(run: RunSeries, metrics: dict[str, float], name: str, description: str = ""):
    """The in-process loop's summary figure (:func:`vortex_sim.plots.closed_loop_figure`:
    map, path errors, heading, speed, depth and attitude, thruster forces) of a recorded run."""
    from types import SimpleNamespace

    from .plots import closed_loop_figure
    along, cross, heading = path_errors(run)
    if run.forces.size:      # the command in force at each odometry stamp (zero before the first)
        k = np.searchsorted(run.forces_t, run.t, side="right") - 1
        f = np.where((k >= 0)[:, None], run.forces[np.clip(k, 0, None)], 0.0)
    else:
        f = np.zeros((len(run.t), 8))
    z_d = np.where(np.isfinite(run.z_d), run.z_d, run.ref[:, reference_index("z_d")])
    shim = SimpleNamespace(
        t=run.t, eta=run.eta, nu=run.nu, eta_d=run.ref[:, _XD:_XD + 3],
        u_d=run.ref[:, reference_index("u_d")], z_d=z_d, along=along, cross=cross,
        heading_error=heading, f=f, path=run.path, metrics=metrics,
        scenario=SimpleNamespace(name=name, description=description,
                                 waypoints=run.waypoints))
    return closed_loop_figure(shim, title=f"{name}: {description}" if description else name)
