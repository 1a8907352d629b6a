"""In-process mission loop (no ROS): the supervisor, guidance, control, allocation and the plant
in a world with its perception emulator, wired in one deterministic loop.

The same cores as the ROS graph of a mission scenario (vortex-sil): the mission, risk and
control-mode managers tick at the camera rate on what the perception emulator sees; the path
generator builds the stepwise path from the mission's waypoint lists; guidance, the control
cycle, allocation and the 6-DOF plant run at the control rate. In lockstep SIL the graph runs
the supervisor in rounds at the same steps and in the same order (vortex_sim/lockstep.py), so a
SIL mission has this loop's states at its times; the loop is for fast tests and studies of the
mission logic.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from vortex_common.config import ConfigError
from vortex_common.control_modes import ControlMode
from vortex_control.cycle import ControlCycle
from vortex_control.thruster_health import FaultTolerantAllocator
from vortex_control.vehicle import VehicleParams, load_vehicle
from vortex_guidance.modes import ModeGuidance
from vortex_guidance.path import PathFeed, extends
from vortex_supervisor.control_mode import ControlModeManager
from vortex_supervisor.health import RISK_MANAGER_SILENT, HealthInputs
from vortex_supervisor.mission import MissionManager, Perceived, Zones
from vortex_supervisor.risk import RiskManager, RiskParams
from vortex_supervisor.world_model import OBSTACLE, WorldModelParams

from .model import PlantParams, VehicleModel
from .perception import Perception, PerceptionSettings
from .scenario import Scenario, node_parameters

NS = 1_000_000_000


@dataclass
class MissionLoopResult:
    """A mission run in-process.

    t (N,) [s]; eta (N, 6); nu (N, 6); u_d (N,) [m/s]; z_d (N,) commanded depth [m];
    states [(t, state)] (each change); holds [(t, health condition held for, "" none)] (each
    change, as the mission state's text shows it); modes [(t, mode)]; risk [(t, bool)];
    obstacles (N, k, 4) true obstacle states; manager : the mission manager at the end.
    """

    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    u_d: np.ndarray
    z_d: np.ndarray
    states: list[tuple[float, str]]
    modes: list[tuple[float, str]]
    risk: list[tuple[float, bool]]
    obstacles: np.ndarray
    manager: MissionManager
    log: list[str] = field(default_factory=list)
    holds: list[tuple[float, str]] = field(default_factory=list)

    @property
    def outcome(self) -> str:
        return self.states[-1][1] if self.states else ""


def world_model_params(scenario: Scenario) -> WorldModelParams:
    """The world model's parameters of a mission scenario: perception's camera zones, the
    basin's outline as the operating area (what vortex-sil gives the nodes too)."""
    z = (scenario.perception or PerceptionSettings()).zones
    area = tuple((float(x), float(y)) for x, y in scenario.world.basin.outline) \
        if scenario.world is not None else ()
    return WorldModelParams(front_range_m=z.front_range_m,
                            front_half_angle_deg=z.front_half_angle_deg,
                            bottom_radius_m=z.bottom_radius_m, area=area)


def run_mission_loop(scenario: Scenario, vehicle: VehicleParams | None = None, *,
                     store_path: str | Path | None = None,
                     manager: MissionManager | None = None,
                     model: VehicleModel | None = None,
                     t0: float = 0.0,
                     stop: Callable[[MissionManager, float], bool] | None = None,
                     risk_params: RiskParams = RiskParams(),
                     progress: Callable[[float, float], None] | None = None
                     ) -> MissionLoopResult:
    """Run a mission scenario until the mission ends (plus ``settle``), ``duration`` passes, or
    ``stop(manager, t)`` says so. ``manager``/``model``/``t0`` continue an earlier run (a
    restarted mission manager, for instance)."""
    if scenario.mission is None or scenario.world is None:
        raise ConfigError(f"{scenario.source}: not a mission scenario (needs mission and world)")
    if scenario.thruster_faults:
        raise ConfigError(f"{scenario.source}: thruster_faults: the in-process mission loop has no "
                          f"thruster faults; run the scenario with vortex-sil")
    vehicle = vehicle or load_vehicle()
    tn = scenario.tuning
    dt = tn.dt
    settings = scenario.perception or PerceptionSettings()
    perception = Perception(scenario.world, settings.zones,
                            settings.realism if settings.realism.active else None, settings.seed)
    camera_every = max(1, int(round(1.0 / (settings.camera_rate_hz * dt))))
    log: list[str] = []
    world = world_model_params(scenario)
    mm = manager or MissionManager(
        scenario.mission, store_path=store_path, start_delay_s=scenario.mission_start_delay,
        zones=Zones(settings.zones.front_range_m,
                    math.radians(settings.zones.front_half_angle_deg), settings.camera_rate_hz),
        log=log.append, lam=tn.lam, world=world)
    risk = RiskManager(risk_params, log=log.append, world=world)
    cm = ControlModeManager(log=log.append, risk_timeout_s=scenario.mission.health.specs[
        RISK_MANAGER_SILENT].after_s)
    if model is None:
        plant = PlantParams.from_vehicle(vehicle, alpha=scenario.alpha, bias=scenario.bias,
                                         bias_slow=scenario.bias_slow,
                                         bias_period=scenario.bias_period)
        model = VehicleModel(plant, eta0=scenario.eta0)
    guidance = ModeGuidance(tn.speed, tn.mu, tn.dp, dt=dt, mode=ControlMode.DP)
    # the nodes' parameters of the tuning, built into the cores as the nodes build them: the
    # stack's allocation (weights, priorities, the failure detector as the tuning sets it,
    # modelling the thrusters as this plant has them); the lead filter acts on what it attains
    params = node_parameters(tn)
    allocator = FaultTolerantAllocator.from_params(params["thrust_allocator"], vehicle,
                                                   time_constant=model.params.time_constant,
                                                   saturate=model.params.saturate)
    cycle = ControlCycle.from_params(params["controller"], vehicle, allocator)
    n_max = int(math.ceil((scenario.duration - t0) / dt)) + 1
    rows = {k: [] for k in ("t", "eta", "nu", "u_d", "z_d", "obst")}
    states: list[tuple[float, str]] = []
    holds: list[tuple[float, str]] = []
    modes: list[tuple[float, str]] = []
    risks: list[tuple[float, bool]] = []
    path, gen_seen, n_seen, depth = None, -1, -1, 0.0
    setpoint = speed = None
    out = c = None
    t_end = None
    sub_dt = dt / tn.substeps
    next_report = 10.0
    # the scenario's sensor faults (vortex_sim.sensor_faults): what the supervisor hears
    faults = scenario.sensor_faults
    heard_odometry = heard_perception = heard_risk = t0
    seen = (model.x[:6].copy(), model.x[6:12].copy())
    handling = False
    for k in range(n_max):
        t = t0 + k * dt
        x = model.x
        eta, nu = x[:6].copy(), x[6:12].copy()
        allocator.odometry(t, eta, nu)
        if k % camera_every == 0:
            t_ns = int(round(t * NS))
            obs = perception.observe(t_ns, eta)
            odometry = not faults.odometry_out(t)
            silent = faults.perception_out(t)
            if odometry:
                heard_odometry, seen = t, (eta, nu)
            if not silent:
                heard_perception = t
            # the risk manager answers each obstacle frame (its heartbeat) and judges it against
            # fresh odometry only (its node)
            if not silent:
                heard_risk = t
                cm.heartbeat(t)
                if odometry:
                    handling = risk.step(t, eta, obs.obstacles)
            if not risks or risks[-1][1] != handling:
                risks.append((t, handling))
            # the hydrophones listen to the pinger the mission selected at its last step (as
            # the perception node does): each bearing says which pinger it is of
            hz = mm.commands().pinger_hz
            if silent:
                perceived = Perceived()
            else:
                frames = {c_: [v] for c_, v in obs.objects.items()}
                frames[OBSTACLE] = [obs.obstacles]
                perceived = Perceived(objects=frames, obstacles=obs.obstacles, pinger_hz=hz,
                                      pinger=obs.pinger_bearing(hz) if hz is not None else None,
                                      pinger_t=t)
            health = None
            if faults.active:
                b = faults.battery
                health = HealthInputs(
                    leak=faults.leak(t), battery_percent=None if b is None else b.percent(t),
                    battery_v=None if b is None else b.voltage(t),
                    odometry_age_s=t - heard_odometry, perception_age_s=t - heard_perception,
                    risk_age_s=t - heard_risk)
            cmd = mm.step(t, seen[0], seen[1], perceived, risk=handling, health=health)
            if not states or states[-1][1] != cmd.state:
                states.append((t, cmd.state))
            if (holds[-1][1] if holds else "") != cmd.hold:
                holds.append((t, cmd.hold))
            # what the nodes would publish, in the order the mission manager publishes it
            if cmd.speed > 0.0 and cmd.speed != speed:
                speed = cmd.speed
                guidance.set_speed(speed)
            if cmd.setpoint is not None and cmd.setpoint != setpoint:
                setpoint = cmd.setpoint
                guidance.set_setpoint(setpoint[0], setpoint[1], setpoint[2], setpoint[3])
            if cmd.waypoints is not None and (cmd.generation, len(cmd.waypoints)) != (gen_seen,
                                                                                        n_seen):
                gen_seen, n_seen = cmd.generation, len(cmd.waypoints)
                # as the guidance node takes the path generator's segments: a grown list
                # appended to the path, built a few segments per step ahead of s
                if cmd.depth == depth and extends(path, cmd.waypoints):
                    path.append(cmd.waypoints[len(path.waypoints):])
                else:
                    path, depth = PathFeed(cmd.waypoints, tn.lam), cmd.depth
                    guidance.set_path(path, depth)
            cm.update(request=cmd.mode, risk=handling)
            mode = cm.watch(t)
            if not modes or modes[-1][1] != mode:
                modes.append((t, mode))
                guidance.set_mode(mode)
            if mm.done and t_end is None:
                t_end = t + scenario.settle
            if stop is not None and stop(mm, t):
                t_end = t
        if out is not None:
            guidance.advance(out, dt)
            cycle.integrate(c, dt)
        out = guidance.reference(eta[[0, 1, 5]], eta[2])
        c = cycle.step(eta, nu, out.ref, out.z_d)
        f = allocator.allocate(c.tau).f
        rows["t"].append(t)
        rows["eta"].append(eta)
        rows["nu"].append(nu)
        rows["u_d"].append(out.u_d)
        rows["z_d"].append(out.z_d)
        rows["obst"].append(scenario.world.obstacle_states(t))
        if t_end is not None and t >= t_end:
            break
        for _ in range(tn.substeps):
            model.step(f, sub_dt)
        if progress is not None and t >= next_report:
            progress(t, scenario.duration)
            next_report += 10.0
    n_obst = len(scenario.world.obstacles)
    return MissionLoopResult(t=np.array(rows["t"]), eta=np.array(rows["eta"]),
                             nu=np.array(rows["nu"]), u_d=np.array(rows["u_d"]),
                             z_d=np.array(rows["z_d"]), states=states, modes=modes, risk=risks,
                             obstacles=np.array(rows["obst"]).reshape(len(rows["t"]), n_obst, 4),
                             manager=mm, log=log, holds=holds)
