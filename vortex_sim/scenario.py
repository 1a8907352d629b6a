"""Scenario and tuning files: read, merge and check them into frozen dataclasses (no ROS).

A scenario (``config/scenarios/*.yaml``) gives the waypoints, depth, start pose, model error,
bias, duration and tuning overrides, and optionally a world (``config/worlds/``) with the
perception emulator's settings; the tuning defaults come from ``config/tuning.yaml``
(ROS 2 params-file format). Every mistake is a :class:`ConfigError` naming file and field.
"""
from __future__ import annotations

import copy
import dataclasses
import math
import os
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from vortex_control.allocation import AllocationSettings, format_priority
from vortex_control.backstepping import BacksteppingGains
from vortex_control.failure_detector import DetectorParams
from vortex_control.depth import LevelParams
from vortex_common.config import (MAX_POSITION_M, ConfigError, as_float, as_matrix,
                                   config_path, load_yaml, ros_parameters)
from vortex_guidance.path import PathError, check_waypoints
from vortex_guidance.modes import DpParams
from vortex_guidance.speed import SpeedParams

from .perception import PerceptionSettings, settings_from_dict
from vortex_supervisor.mission_file import Mission, load_mission

from .faults import ThrusterFault, faults_from_list
from .sensor_faults import SENSOR_FAULT_FIELDS, SensorFaults, sensor_faults_from_dict
from .world import COIN_FLIPS, World, world_from_dict
from .world_file import load_world, world_data, world_path
from .world_gen import seed_of

#: Nodes of config/tuning.yaml and the parameters each may set.
TUNING_FIELDS: dict[str, tuple[str, ...]] = {
    "path_generator": ("lambda",),
    "guidance": ("u_max", "a_max", "mu", "ramp_offset_m", "transition_speed_fraction", "dwell_s",
                 "dp_omega", "dp_speed_max", "dp_yaw_rate_max", "risk_deceleration"),
    "controller": ("K1", "K2", "kappa", "Ki", "xi_max", "depth_omega_ref", "depth_zeta_ref",
                   "depth_Kp", "depth_Ki", "depth_Kd", "roll_Kp", "roll_Kd", "pitch_Kp",
                   "pitch_Kd", "lag_compensation_s", "lag_filter_s", "control_period_s"),
    "thrust_allocator": ("dof_weights", "thruster_weights", "priority", "failure_detection",
                         "detection_threshold", "detection_confirm_s", "detection_min_force_N",
                         "odometry_velocity_noise"),
    "simulator": ("substeps",),
}

SCENARIO_FIELDS = ("name", "description", "world", "obstacles", "perception", "waypoints", "mission",
                   "mission_start_delay_s", "depth_m", "start", "model_error_alpha", "bias",
                   "bias_slow", "bias_period_s", "thruster_time_constant_s", "duration_s",
                   "settle_s", "tuning", "thruster_faults", *SENSOR_FAULT_FIELDS)


@dataclass(frozen=True)
class DepthGains:
    """Depth reference model and PID gains (sec. 3.5.4); M33/D33 come from the vehicle."""

    omega_ref: float
    zeta_ref: float
    Kp: float
    Ki: float
    Kd: float


@dataclass(frozen=True)
class Tuning:
    """All tuning of the stack, checked.

    lam : path lambda [m]; speed : SpeedParams; mu : update-law gain; dp : the DP setpoint
    reference model; gains : backstepping; depth : DepthGains; level : LevelParams; dt : control
    period [s]; substeps : plant RK4 steps per control period; allocation : what the thrust
    allocator minimises (weights, priorities); detector : the failure detector's settings.
    """

    lam: float
    speed: SpeedParams
    mu: float
    dp: DpParams
    gains: BacksteppingGains
    depth: DepthGains
    level: LevelParams
    lag_compensation: float
    lag_filter: float
    dt: float
    substeps: int
    allocation: AllocationSettings
    detector: DetectorParams | None = None


@dataclass(frozen=True)
class Scenario:
    """A checked scenario.

    Attributes
    ----------
    name, description : str
    waypoints : (k, 2) ndarray   a fixed route: [north, east] in odom (NED) [m], k >= 2; None
                                 with a mission
    depth : float                commanded depth z_d of the route [m] (positive down); with a
                                 mission the depth the vehicle starts at
    eta0 : (6,) ndarray          start pose [x, y, z, phi, theta, psi] [m, rad]
    alpha : float                model error factor of eq. (7.1)
    bias : (6,) ndarray          constant body bias wrench b [N, N m]
    bias_slow : (6,) ndarray     amplitude of a slow sinusoidal bias on top of it [N, N m]
    bias_period : float          its period [s] (0 without one)
    thruster_time_constant : float or None
                                 the plant's thruster lag [s] (0 = none); None: the vehicle's
    duration : float             longest run [s]
    settle : float               time kept after the path is done (DP at the last waypoint) [s]
    tuning : Tuning
    source : str                 where it was read from
    world : World or None        the RoboSub world (vortex-sil then starts the perception node)
    perception : PerceptionSettings or None   the perception emulator's settings (with a world)
    mission : Mission or None    the mission file (with a world): vortex-sil then runs the
                                 supervisor instead of the waypoint source
    mission_start_delay : float  the mission starts by itself this long after the start [s]
    thruster_faults : tuple of ThrusterFault   failures during the run (vortex_sim.faults)
    sensor_faults : SensorFaults   a leak, a draining battery, odometry or perception outages
                                 (vortex_sim.sensor_faults; with a mission)
    """

    name: str
    description: str
    waypoints: np.ndarray
    depth: float
    eta0: np.ndarray
    alpha: float
    bias: np.ndarray
    bias_slow: np.ndarray
    bias_period: float
    thruster_time_constant: float | None
    duration: float
    settle: float
    tuning: Tuning
    source: str
    world: World | None = None
    perception: PerceptionSettings | None = None
    mission: Mission | None = None
    mission_start_delay: float = 2.0
    thruster_faults: tuple[ThrusterFault, ...] = ()
    sensor_faults: SensorFaults = SensorFaults()

    def replace_tuning(self, **changes: Any) -> "Scenario":
        """A copy with tuning parameters changed, e.g. ``replace_tuning(guidance={'mu': 0.0})``."""
        sections = _merge(_tuning_sections(self.tuning), changes)
        return dataclasses.replace(self, tuning=tuning_from_sections(sections, "override"))


def _check_keys(section: Mapping[str, Any], allowed: tuple[str, ...], where: str) -> None:
    for key in section:
        if key not in allowed:
            raise ConfigError(f"{where}: unknown field '{key}' (allowed: {', '.join(allowed)})")


def _merge(base: dict[str, dict[str, Any]], over: Mapping[str, Any] | None) -> dict[str, dict[str, Any]]:
    out = copy.deepcopy(base)
    for node, values in (over or {}).items():
        if node not in TUNING_FIELDS:
            raise ConfigError(f"tuning: unknown node '{node}' (allowed: {', '.join(TUNING_FIELDS)})")
        if not isinstance(values, Mapping):
            raise ConfigError(f"tuning.{node}: expected a mapping of parameters")
        _check_keys(values, TUNING_FIELDS[node], f"tuning.{node}")
        out.setdefault(node, {}).update(values)
    return out


def _tuning_sections(t: Tuning) -> dict[str, dict[str, Any]]:
    g = t.gains
    allocation = {"dof_weights": list(t.allocation.dof_weights),
                  "priority": format_priority(t.allocation.priority),
                  **({"thruster_weights": list(t.allocation.thruster_weights)}
                     if t.allocation.thruster_weights is not None else {})}
    return {
        "path_generator": {"lambda": t.lam},
        "guidance": {"u_max": t.speed.u_max, "a_max": t.speed.a_max, "mu": t.mu,
                     "ramp_offset_m": t.speed.ramp_offset_m,
                     "transition_speed_fraction": t.speed.transition_speed_fraction,
                     "dwell_s": t.speed.dwell_s,
                     "dp_omega": t.dp.omega, "dp_speed_max": t.dp.speed_max,
                     "dp_yaw_rate_max": t.dp.yaw_rate_max,
                     "risk_deceleration": t.dp.risk_deceleration},
        "controller": {"K1": np.diag(g.K1).tolist(), "K2": np.diag(g.K2).tolist(),
                       "kappa": g.kappa, "Ki": np.diag(g.Ki).tolist(), "xi_max": g.xi_max.tolist(),
                       "depth_omega_ref": t.depth.omega_ref, "depth_zeta_ref": t.depth.zeta_ref,
                       "depth_Kp": t.depth.Kp, "depth_Ki": t.depth.Ki, "depth_Kd": t.depth.Kd,
                       "roll_Kp": t.level.Kp_roll, "roll_Kd": t.level.Kd_roll,
                       "pitch_Kp": t.level.Kp_pitch, "pitch_Kd": t.level.Kd_pitch,
                       "lag_compensation_s": t.lag_compensation, "lag_filter_s": t.lag_filter,
                       "control_period_s": t.dt},
        "thrust_allocator": {**allocation, **_detector_section(t.detector)},
        "simulator": {"substeps": t.substeps},
    }


def node_parameters(t: Tuning) -> dict[str, dict[str, Any]]:
    """The nodes' parameters of a tuning, ``{node: {param: value}}``: the tuning's sections, and
    the allocation settings for the controller as well (tuning.yaml gives them in "/**": the
    controller's lead filter acts on what the same allocator attains)."""
    out = _tuning_sections(t)
    out["controller"].update({k: copy.deepcopy(out["thrust_allocator"][k]) for k in
                              ("dof_weights", "priority", "thruster_weights")
                              if k in out["thrust_allocator"]})
    return out


def _detector_section(d: DetectorParams | None) -> dict[str, Any]:
    p = d or DetectorParams()
    return {"failure_detection": d is not None, "detection_threshold": p.threshold,
            "detection_confirm_s": p.confirm_s, "detection_min_force_N": p.min_force,
            "odometry_velocity_noise": list(p.velocity_noise)}


def detector_from_values(enabled: Any, threshold: Any, confirm_s: Any, min_force: Any,
                         velocity_noise: Any, source: str) -> DetectorParams | None:
    """The failure detector's tuning (thrust_allocator section), None when it is off."""
    if not isinstance(enabled, bool):
        raise ConfigError(f"{source}: thrust_allocator.failure_detection: expected true or "
                          f"false, got {enabled!r}")
    noise = as_matrix(velocity_noise, (2,), f"{source}: thrust_allocator.odometry_velocity_noise")
    try:
        params = DetectorParams(
            threshold=as_float(threshold, f"{source}: thrust_allocator.detection_threshold"),
            confirm_s=as_float(confirm_s, f"{source}: thrust_allocator.detection_confirm_s"),
            min_force=as_float(min_force, f"{source}: thrust_allocator.detection_min_force_N"),
            velocity_noise=(float(noise[0]), float(noise[1])))
    except ConfigError:
        raise
    except ValueError as exc:
        raise ConfigError(f"{source}: thrust_allocator.{exc}") from None
    return params if enabled else None


def tuning_from_sections(sec: Mapping[str, Mapping[str, Any]], source: str) -> Tuning:
    """Build :class:`Tuning` from ``{node: {param: value}}``; every parameter is required."""
    def get(node: str, key: str) -> Any:
        try:
            return sec[node][key]
        except KeyError:
            raise ConfigError(f"{source}: {node}: missing parameter '{key}'") from None

    def num(node: str, key: str, **kw: Any) -> float:
        return as_float(get(node, key), f"{source}: {node}.{key}", **kw)

    def vec(node: str, key: str) -> list[float]:
        return as_matrix(get(node, key), (3,), f"{source}: {node}.{key}").tolist()

    for node, keys in TUNING_FIELDS.items():
        _check_keys(sec.get(node, {}), keys, f"{source}: {node}")
    lam = num("path_generator", "lambda", low=0.0, low_open=True)
    try:
        speed = SpeedParams(u_max=num("guidance", "u_max"), a_max=num("guidance", "a_max"),
                            ramp_offset_m=num("guidance", "ramp_offset_m"),
                            transition_speed_fraction=num("guidance", "transition_speed_fraction"),
                            dwell_s=num("guidance", "dwell_s"))
        gains = BacksteppingGains.from_values(
            K1=vec("controller", "K1"), K2=vec("controller", "K2"),
            kappa=num("controller", "kappa"), Ki=vec("controller", "Ki"),
            xi_max=as_matrix(get("controller", "xi_max"), (3,),
                             f"{source}: controller.xi_max").tolist())
        dp = DpParams(omega=num("guidance", "dp_omega"), speed_max=num("guidance", "dp_speed_max"),
                      yaw_rate_max=num("guidance", "dp_yaw_rate_max"),
                      risk_deceleration=num("guidance", "risk_deceleration"))
        level = LevelParams(Kp_roll=num("controller", "roll_Kp", low=0.0),
                            Kd_roll=num("controller", "roll_Kd", low=0.0),
                            Kp_pitch=num("controller", "pitch_Kp", low=0.0),
                            Kd_pitch=num("controller", "pitch_Kd", low=0.0))
    except ConfigError:
        raise
    except ValueError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    depth = DepthGains(omega_ref=num("controller", "depth_omega_ref", low=0.0, low_open=True),
                       zeta_ref=num("controller", "depth_zeta_ref", low=0.0, low_open=True),
                       Kp=num("controller", "depth_Kp", low=0.0),
                       Ki=num("controller", "depth_Ki", low=0.0),
                       Kd=num("controller", "depth_Kd", low=0.0))
    mu = num("guidance", "mu", low=0.0)
    lag_comp = num("controller", "lag_compensation_s", low=0.0, high=5.0)
    lag_filter = num("controller", "lag_filter_s", low=0.0, low_open=True, high=5.0)
    dt = num("controller", "control_period_s", low=0.0, low_open=True, high=1.0)
    sub = get("simulator", "substeps")
    if isinstance(sub, bool) or not isinstance(sub, int) or not 1 <= sub <= 100:
        raise ConfigError(f"{source}: simulator.substeps: expected an integer in 1..100, got {sub!r}")
    try:
        allocation = AllocationSettings.from_values(
            as_matrix(get("thrust_allocator", "dof_weights"), (6,),
                      f"{source}: thrust_allocator.dof_weights").tolist(),
            sec.get("thrust_allocator", {}).get("thruster_weights"),
            get("thrust_allocator", "priority"))
    except ConfigError:
        raise
    except ValueError as exc:
        raise ConfigError(f"{source}: thrust_allocator.{exc}") from None
    detector = detector_from_values(
        get("thrust_allocator", "failure_detection"), get("thrust_allocator", "detection_threshold"),
        get("thrust_allocator", "detection_confirm_s"),
        get("thrust_allocator", "detection_min_force_N"),
        get("thrust_allocator", "odometry_velocity_noise"), source)
    return Tuning(lam=lam, speed=speed, mu=mu, dp=dp, gains=gains, depth=depth, level=level,
                  lag_compensation=lag_comp, lag_filter=lag_filter, dt=dt, substeps=sub,
                  allocation=allocation, detector=detector)


def load_tuning(path: str | os.PathLike[str] = "tuning.yaml",
                overrides: Mapping[str, Any] | None = None) -> Tuning:
    """Load ``config/tuning.yaml`` (params-file format), apply ``overrides`` and check it."""
    p = config_path(path)
    data = load_yaml(p)
    sections = {node: ros_parameters(data, node, str(p), TUNING_FIELDS[node])
                for node in TUNING_FIELDS}
    return tuning_from_sections(_merge(sections, overrides), str(p))


def scenario_from_dict(data: Mapping[str, Any], source: str,
                       tuning_path: str | os.PathLike[str] = "tuning.yaml") -> Scenario:
    """Check a scenario mapping (see ``config/scenarios/path_a.yaml`` for the fields)."""
    _check_keys(data, SCENARIO_FIELDS, source)
    mission = None
    if data.get("mission") is not None:
        if data.get("waypoints") is not None:
            raise ConfigError(f"{source}: mission: give a mission or waypoints, not both")
        if data.get("world") is None:
            raise ConfigError(f"{source}: mission: needs a world (the field 'world') to see")
        mission = _mission(data["mission"], source)
        wp = None
    elif "mission_start_delay_s" in data:
        raise ConfigError(f"{source}: mission_start_delay_s: only with a mission")
    else:
        raw = data.get("waypoints")
        if not isinstance(raw, list) or len(raw) < 2:
            raise ConfigError(f"{source}: waypoints: expected a list of at least 2 [north, east] "
                              "pairs (or a mission)")
        wp = as_matrix(raw, (len(raw), 2), f"{source}: waypoints")
        steps = np.linalg.norm(np.diff(wp, axis=0), axis=1)
        if np.any(steps < 1e-6):
            k = int(np.argmax(steps < 1e-6)) + 1
            raise ConfigError(f"{source}: waypoints[{k}]: coincides with the waypoint before it")
        far = np.abs(wp) > MAX_POSITION_M
        if np.any(far):                # the path generator would refuse it, and the run stall
            k = int(np.argmax(far.any(axis=1)))
            raise ConfigError(f"{source}: waypoints[{k}]: {wp[k].tolist()} is beyond the "
                              f"+-{MAX_POSITION_M:g} m a waypoint may be")
    start_delay = as_float(data.get("mission_start_delay_s", 2.0),
                           f"{source}: mission_start_delay_s", low=0.0, high=3600.0)
    depth = as_float(data.get("depth_m", 1.0), f"{source}: depth_m", low=0.0)
    world = None
    if data.get("world") is not None:
        world = _world(data["world"], source)
        if "obstacles" in data:
            world = _with_obstacles(world, data["obstacles"], source)
    elif "obstacles" in data:
        raise ConfigError(f"{source}: obstacles: needs a world (the field 'world')")
    perception = None
    if world is not None:
        perception = settings_from_dict(data.get("perception") or {}, f"{source}: perception")
    elif data.get("perception") is not None:
        raise ConfigError(f"{source}: perception: needs a world (the field 'world')")
    start = data.get("start") or {}
    if not isinstance(start, Mapping):
        raise ConfigError(f"{source}: start: expected a mapping with position_m and yaw_deg, "
                          "or coin_flip")
    _check_keys(start, ("position_m", "yaw_deg", "coin_flip"), f"{source}: start")
    if wp is None and "coin_flip" not in start and "position_m" not in start:
        raise ConfigError(f"{source}: start: a mission starts from the dock (coin_flip) or from "
                          "position_m")
    if "coin_flip" in start:
        # sec. 2.6: the coin flip sets the initial heading; the vehicle goes in at the dock's
        # launch point, at the scenario's depth unless position_m says otherwise.
        flip = start["coin_flip"]
        if world is None:
            raise ConfigError(f"{source}: start.coin_flip: needs a world (its dock)")
        if flip not in COIN_FLIPS:
            raise ConfigError(f"{source}: start.coin_flip: '{flip}' is not one of "
                              f"{', '.join(COIN_FLIPS)}")
        if "yaw_deg" in start:
            raise ConfigError(f"{source}: start: give coin_flip or yaw_deg, not both")
        lp = world.dock.launch_point
        pos = as_matrix(start.get("position_m", [lp[0], lp[1], depth]), (3,),
                        f"{source}: start.position_m")
        yaw = world.start_yaw(flip)
    else:
        pos = as_matrix(start["position_m"] if wp is None else
                        start.get("position_m", [wp[0, 0], wp[0, 1], depth]), (3,),
                        f"{source}: start.position_m")
        if "yaw_deg" in start:
            yaw = math.radians(as_float(start["yaw_deg"], f"{source}: start.yaw_deg"))
        elif wp is not None:
            chord = wp[1] - wp[0]
            yaw = math.atan2(chord[1], chord[0])
        else:
            yaw = 0.0
    eta0 = np.array([pos[0], pos[1], pos[2], 0.0, 0.0, yaw])
    alpha = as_float(data.get("model_error_alpha", 0.0), f"{source}: model_error_alpha",
                     low=-0.9, high=0.9)
    bias = as_matrix(data.get("bias", [0.0] * 6), (6,), f"{source}: bias")
    bias_slow = as_matrix(data.get("bias_slow", [0.0] * 6), (6,), f"{source}: bias_slow")
    bias_period = as_float(data.get("bias_period_s", 0.0), f"{source}: bias_period_s", low=0.0)
    if np.any(bias_slow) and bias_period == 0.0:
        raise ConfigError(f"{source}: bias_period_s: must be > 0 when bias_slow is given")
    tc = data.get("thruster_time_constant_s")
    tc = None if tc is None else as_float(tc, f"{source}: thruster_time_constant_s", low=0.0,
                                          high=10.0)
    duration = as_float(data.get("duration_s", 300.0), f"{source}: duration_s", low=0.0,
                        low_open=True, high=36000.0)
    settle = as_float(data.get("settle_s", 5.0), f"{source}: settle_s", low=0.0)
    tp = config_path(tuning_path)
    tdata = load_yaml(tp)
    sections = {node: ros_parameters(tdata, node, str(tp), TUNING_FIELDS[node])
                for node in TUNING_FIELDS}
    tuning_over = data.get("tuning") or {}
    if not isinstance(tuning_over, Mapping):
        raise ConfigError(f"{source}: tuning: expected a mapping of node: {{parameter: value}}")
    try:
        tuning = tuning_from_sections(_merge(sections, tuning_over), source)
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(source) else f"{source}: {msg}") from None
    # What the path generator would refuse at run time (a reversal the heading is undefined
    # for, lambda too large for the spacing) is refused here, before anything starts.
    try:
        if wp is not None:                  # (a mission's routes are checked as they come)
            check_waypoints(wp, tuning.lam)
    except PathError as exc:
        where = f"waypoints[{exc.index}]" if exc.index is not None else "waypoints"
        raise ConfigError(f"{source}: {where}: {exc}") from None
    name = str(data.get("name", os.path.splitext(os.path.basename(source))[0]))
    return Scenario(name=name, description=str(data.get("description", "")), waypoints=wp,
                    depth=depth, eta0=eta0, alpha=alpha, bias=bias, bias_slow=bias_slow,
                    bias_period=bias_period, thruster_time_constant=tc, duration=duration,
                    settle=settle, tuning=tuning, source=source, world=world,
                    perception=perception, mission=mission, mission_start_delay=start_delay,
                    thruster_faults=faults_from_list(data.get("thruster_faults"), source),
                    sensor_faults=sensor_faults_from_dict(data, source))


def _with_obstacles(world: World, obstacles: Any, source: str) -> World:
    """``world`` with its dynamic obstacles replaced by the scenario's (world-file format; [] for
    none), checked as the world file's own would be."""
    data = dict(world_data(world.source)[0])
    data["obstacles"] = obstacles
    try:
        return world_from_dict(data, f"{source}: obstacles (in {os.path.basename(world.source)})")
    except ConfigError as exc:
        raise ConfigError(str(exc)) from None


def _mission(value: Any, source: str) -> Mission:
    """The scenario's mission: a name in config/missions/, or a path (relative to the scenario's
    folder first)."""
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{source}: mission: expected a mission name or file, got {value!r}")
    beside = os.path.join(os.path.dirname(source), value)
    try:
        return load_mission(beside if os.path.isfile(beside) else value)
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if ": " in msg and "no such file" not in msg
                          else f"{source}: mission: {msg}") from None


def _world(value: Any, source: str) -> World:
    """The scenario's world: a name in config/worlds/, a path (relative to the scenario's
    folder first), or ``generated:N`` (the course drawn from seed N, :mod:`.world_gen`)."""
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(f"{source}: world: expected a world name or file, got {value!r}")
    beside = os.path.join(os.path.dirname(source), value)
    if os.path.isfile(beside):
        return load_world(beside)
    try:
        if seed_of(value) is None:
            world_path(value)
    except ConfigError as exc:
        raise ConfigError(f"{source}: world: {exc}") from None
    return load_world(value)


def load_scenario(path: str | os.PathLike[str],
                  tuning_path: str | os.PathLike[str] = "tuning.yaml") -> Scenario:
    """Load a scenario file; a bare name such as ``path_a`` means ``config/scenarios/path_a.yaml``."""
    p = str(path)
    if not os.path.exists(p) and not p.endswith((".yaml", ".yml")):
        p = os.path.join("scenarios", p + ".yaml")
    resolved = config_path(p)
    return scenario_from_dict(load_yaml(resolved), str(resolved), tuning_path)
