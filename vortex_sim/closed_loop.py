"""In-process closed loop (no ROS): path generation, guidance, control, allocation and the plant.

The same cores the ROS nodes wrap, wired in one deterministic loop; used by tests, the demo and
the parameter studies. Returns the time series and summary metrics of a run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from vortex_common.angles import wrap_to_pi
from vortex_common.config import ConfigError
from vortex_control.backstepping import lyapunov_V2
from vortex_control.cycle import ControlCycle
from vortex_control.thruster_health import FaultTolerantAllocator
from vortex_control.vehicle import ThrusterParams, VehicleParams, load_vehicle
from vortex_guidance.modes import ModeGuidance
from vortex_guidance.path import PathFeed, StepwisePath
from vortex_guidance.path import build_path  # noqa: F401 - used from here by bag_metrics, results

from .faults import FaultSchedule, sim_time_ns
from .model import PlantParams, VehicleModel
from .scenario import Scenario, node_parameters

ETA3 = np.array([0, 1, 5])  # x, y, psi in a 6-DOF pose


@dataclass
class ClosedLoopResult:
    """Time series of one run (row k is the state at t[k] and what was commanded then).

    Arrays: t (N,) [s]; eta (N, 6); nu (N, 6); eta_d (N, 3) [x_d, y_d, psi_d]; s (N,);
    u_d (N,) [m/s]; z_d (N,) [m]; tau (N, 6) commanded wrench (after the lag compensation,
    :mod:`vortex_control.lead`); tau_achieved (N, 6) after
    allocation; f_cmd (N, m) and f (N, m) commanded and actual thruster forces [N];
    saturated (N,) bool; along, cross (N,) path-frame errors [m] (4.1e); heading_error (N,) [rad];
    V2 (N,) Lyapunov function of sec. 6.4 (with xi~ = xi, i.e. assuming b = 0).
    ``t_finish`` is when s reached the end of the path (None if it did not); ``metrics`` the summary.
    ``health`` (N, m) the health factors the allocator used at each step (thruster faults of
    the scenario, reported or found by the failure detector); ``detected`` the (t [s], thruster)
    of each failure the detector found.
    """

    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    eta_d: np.ndarray
    s: np.ndarray
    u_d: np.ndarray
    z_d: np.ndarray
    tau: np.ndarray
    tau_achieved: np.ndarray
    f_cmd: np.ndarray
    f: np.ndarray
    saturated: np.ndarray
    along: np.ndarray
    cross: np.ndarray
    heading_error: np.ndarray
    V2: np.ndarray
    t_finish: float | None
    path: StepwisePath
    scenario: Scenario
    metrics: dict[str, float] = field(default_factory=dict)
    health: np.ndarray | None = None
    detected: list[tuple[float, int]] = field(default_factory=list)


def path_frame_errors(p_d: np.ndarray, tangent: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Along- and cross-track errors (4.1e): p - p_d(s) in the path-tangential frame at p_d(s).

    Parameters: p_d (N, 2) reference positions, tangent (N, 2) p_d^s there, xy (N, 2) vehicle
    positions [m]. Returns (along, cross) (N,) [m]; cross is positive to starboard of the path.
    """
    chi = np.arctan2(tangent[:, 1], tangent[:, 0])
    d = xy - p_d
    c, s = np.cos(chi), np.sin(chi)
    return c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]


def distance_to_path(path: StepwisePath, xy: np.ndarray, samples_per_segment: int = 1000) -> np.ndarray:
    """Euclidean distance [m] from each point of ``xy`` (N, 2) to the path.

    The path is a dense polyline; the nearest vertex is found with a k-d tree and the distance
    is then taken to the two polyline pieces beside it (exact for the polyline).
    """
    pts = np.vstack([path.sample(i, np.linspace(0.0, 1.0, samples_per_segment))["p"]
                     for i in range(path.n_segments)])
    _, idx = cKDTree(pts).query(xy)
    best = np.full(len(xy), np.inf)
    for lo in (np.maximum(idx - 1, 0), idx):          # piece before and after the vertex
        hi = np.minimum(lo + 1, len(pts) - 1)
        a, ab = pts[lo], pts[hi] - pts[lo]
        u = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18),
                    0.0, 1.0)
        d = xy - (a + u[:, None] * ab)
        best = np.minimum(best, np.hypot(d[:, 0], d[:, 1]))
    return best


def run_closed_loop(scenario: Scenario, vehicle: VehicleParams | None = None, *,
                    thruster_lag: bool = True, saturate: bool = True,
                    progress: Callable[[float, float], None] | None = None) -> ClosedLoopResult:
    """Run ``scenario`` to the end of its path plus ``settle`` seconds, or ``duration`` at most.

    The controller uses the vehicle's estimates (M, D); the plant uses them scaled by
    1 + alpha (7.1) with the scenario's bias, thruster lag (the scenario's time constant, else
    the vehicle's) and saturation. ``thruster_lag=False`` removes the lag; ``saturate=False``
    removes the force bounds from the allocation and the plant alike (f = T^+ tau, sec. 3.3).
    ``progress(t, duration)`` is called about once per simulated 10 s.
    """
    if scenario.waypoints is None:
        raise ConfigError(f"{scenario.source}: a mission scenario: run it with vortex-sil (or "
                          "vortex_sim.mission_loop), this loop follows fixed waypoints")
    vehicle = vehicle or load_vehicle()
    tn = scenario.tuning
    dt = tn.dt
    plant = PlantParams.from_vehicle(vehicle, alpha=scenario.alpha, bias=scenario.bias,
                                     bias_slow=scenario.bias_slow, bias_period=scenario.bias_period,
                                     thruster_lag=thruster_lag, saturate=saturate,
                                     time_constant=scenario.thruster_time_constant)
    model = VehicleModel(plant, eta0=scenario.eta0)
    # built a few segments per step ahead of s, as the guidance node builds it
    feed = PathFeed(scenario.waypoints, tn.lam)
    path = feed.path
    guidance = ModeGuidance(tn.speed, tn.mu, tn.dp, dt=dt)
    guidance.set_path(feed, scenario.depth)
    M3 = vehicle.M3
    m = vehicle.thrusters.count
    # the nodes' parameters of the tuning, built into the cores as the nodes build them; the
    # detector models the thrusters as this plant has them (lag, saturation)
    params = node_parameters(tn)
    allocator = FaultTolerantAllocator.from_params(params["thrust_allocator"], vehicle,
                                                   time_constant=plant.time_constant,
                                                   saturate=saturate)
    allocate = allocator.allocate if saturate else allocator.base.allocate_unbounded
    faults = FaultSchedule(scenario.thruster_faults, m, scenario.source)
    detected: list[tuple[float, int]] = []
    # (the lead filter acts on the attainable wrench when the thrusters saturate: lead.py)
    cycle = ControlCycle.from_params(params["controller"], vehicle,
                                     allocator if saturate else None)
    n_max = int(math.ceil(scenario.duration / dt)) + 1
    # each step's values appended to lists, stacked after the run (a row written into a
    # preallocated array costs more than the list append, and the recorded arrays are new
    # ones each step: none of them is changed afterwards)
    X: list[np.ndarray] = []                              # plant state [eta, nu, f]
    rec: dict[str, list] = {k: [] for k in ("eta_d", "eta_d_s", "tau", "f_cmd", "z1", "z2",
                                            "xi", "s", "u_d", "z_d", "saturated", "health")}
    (rec_eta_d, rec_eta_d_s, rec_tau, rec_f_cmd, rec_z1, rec_z2, rec_xi, rec_s, rec_u_d,
     rec_z_d, rec_saturated, rec_health) = rec.values()
    t_finish = None
    sub_dt = dt / tn.substeps
    next_report = 10.0
    k = 0
    for k in range(n_max):
        t = k * dt
        t_ns = sim_time_ns(k, dt)                          # the stamp the simulator node sends
        for fault in faults.due(t_ns):
            faults.apply(fault, model)                     # the plant fails at this step ...
            if fault.reported:                             # ... and the vehicle says so
                allocator.report("simulator", faults.reported)
        x = model.x
        # (the detector gets the time as the allocator node has it: stamp / 1e9)
        detected += [(t_ns / 1e9, j) for j in allocator.odometry(t_ns / 1e9, x[:6], x[6:12])]
        eta3 = x[ETA3]
        g = guidance.reference(eta3)
        c = cycle.step(x[:6], x[6:12], g.ref, g.z_d)
        out, tau, zd = c.control, c.tau, c.zd
        alloc = allocate(tau)
        rec_health.append(allocator.health)                # (the factors the allocator used)
        X.append(x)
        rec_eta_d.append(g.ref.eta_d)
        rec_eta_d_s.append(g.ref.eta_d_s)
        rec_tau.append(tau)
        rec_f_cmd.append(alloc.f)
        rec_z1.append(out.z1)
        rec_z2.append(out.z2)
        rec_xi.append(cycle.xi)
        rec_s.append(g.s)
        rec_u_d.append(g.u_d)
        rec_z_d.append(zd[0])
        rec_saturated.append(alloc.saturated)
        if g.finished and t_finish is None:
            t_finish = t
        if t_finish is not None and t >= t_finish + scenario.settle:
            break
        for _ in range(tn.substeps):
            model.step(alloc.f, sub_dt)
        cycle.integrate(c, dt)
        guidance.advance(g, dt)
        if progress is not None and t >= next_report:
            progress(t, scenario.duration)
            next_report += 10.0
    n = k + 1
    feed.complete()                  # the metrics look at the whole path
    data = {key: np.array(v, dtype=float) for key, v in rec.items()}
    saturated, health = data.pop("saturated").astype(bool), data.pop("health")
    Xa = np.array(X)
    data.update(t=dt * np.arange(n), eta=Xa[:, :6].copy(), nu=Xa[:, 6:12].copy(), f=Xa[:, 12:].copy())
    data["tau_achieved"] = data["f_cmd"] @ vehicle.thrusters.T.T
    tangent = data.pop("eta_d_s")[:, :2]
    along, cross = path_frame_errors(data["eta_d"][:, :2], tangent, data["eta"][:, :2])
    heading_error = wrap_to_pi(data["eta"][:, 5] - data["eta_d"][:, 2])
    data["V2"] = lyapunov_V2(data.pop("z1"), data.pop("z2"), data.pop("xi"), M3, tn.gains.Ki)
    result = ClosedLoopResult(saturated=saturated, along=along, cross=cross,
                              heading_error=heading_error, t_finish=t_finish, path=path,
                              scenario=scenario, health=health, detected=detected,
                              **data)
    result.metrics = summarize(result, vehicle.thrusters)
    return result


#: Propeller disk area of a T200 (76 mm propeller) [m^2] and the density of water [kg/m^3]: the
#: ideal (actuator-disk) power of a thrust f is |f|^1.5 / sqrt(2 rho A) (momentum theory). A
#: real thruster draws several times that; the metric compares runs, it is not a battery budget.
PROPELLER_AREA_M2 = math.pi * 0.038 ** 2
WATER_DENSITY = 1000.0


def thrust_energy(t: np.ndarray, forces: np.ndarray) -> float:
    """Ideal (actuator-disk) energy [J] of thruster forces ``forces`` (N, m) [N] held from each
    time of ``t`` (N,) [s] to the next (the last for the period before it)."""
    if len(t) < 2:
        return 0.0
    dt = np.diff(t)
    dt = np.append(dt, dt[-1])
    power = (np.abs(forces) ** 1.5).sum(axis=1) / math.sqrt(2.0 * WATER_DENSITY * PROPELLER_AREA_M2)
    return float(power @ dt)


def summarize(r: ClosedLoopResult, thrusters: ThrusterParams) -> dict[str, float]:
    """Summary metrics of an in-process run (see :func:`path_metrics`)."""
    return path_metrics(r.t, r.eta, r.along, r.cross, r.heading_error, r.z_d, r.t_finish, r.path,
                        r.scenario.waypoints[-1], forces=r.f_cmd, f_min=thrusters.f_min,
                        f_max=thrusters.f_max, nu=r.nu, u_d=r.u_d, forces_t=r.t)


def path_metrics(t: np.ndarray, eta: np.ndarray, along: np.ndarray, cross: np.ndarray,
                 heading_error: np.ndarray, z_d: np.ndarray, t_finish: float | None,
                 path: StepwisePath, final_waypoint: np.ndarray, *, forces: np.ndarray,
                 f_min: np.ndarray, f_max: np.ndarray, nu: np.ndarray, u_d: np.ndarray,
                 forces_t: np.ndarray) -> dict[str, float]:
    """Summary metrics of a run, in-process or read from a bag; errors are taken over the
    path-following phase (until s reaches the end of the path).

    Inputs are the time series of the run: t (N,) [s], eta (N, 6), nu (N, 6), along/cross (N,)
    [m] (4.1e), heading_error (N,) [rad], z_d (N,) depth reference [m], u_d (N,) desired speed
    [m/s], forces (M, m) the thruster commands [N] at times forces_t (M,) [s] with their limits
    f_min, f_max (m,); a command with a thruster at a limit counts as saturated.

    Returns
    -------
    dict with cross_track_max_m / _rms_m (path-frame component), along_track_max_m / _rms_m /
    _mean_m, distance_to_path_max_m / _rms_m (to the nearest point of the whole path: at a sharp
    turn the path-frame component understates it), heading_error_max_deg / _rms_deg,
    speed_error_max_mps / _rms_mps (sqrt(u^2 + v^2) - u_d), yaw_acceleration_rms_deg_s2
    (oscillation: RMS of dr/dt), thrust_energy_J (ideal thruster energy, see
    :func:`thrust_energy`) -- all over the path-following phase -- and duration_s (time to
    reach the end of the path; NaN if it did not), final_position_error_m (at the end of the
    run, from the last waypoint), depth_error_max_m (|z - z_d| over the run),
    saturated_fraction (of the commands), max_thruster_force_N (largest commanded |f|).
    """
    saturated = (np.isclose(forces, f_max, rtol=0.0, atol=1e-9)
                 | np.isclose(forces, f_min, rtol=0.0, atol=1e-9)).any(axis=1)
    t_end = t_finish if t_finish is not None else t[-1]
    follow = t <= t_end
    dist = distance_to_path(path, eta[follow, :2])
    speed_error = np.hypot(nu[follow, 0], nu[follow, 1]) - u_d[follow]
    tf = t[follow]
    r_dot = np.gradient(nu[follow, 5], tf) if tf.size > 1 else np.zeros(1)
    f_follow = forces_t <= t_end
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    return {
        "cross_track_max_m": float(np.abs(cross[follow]).max()),
        "cross_track_rms_m": rms(cross[follow]),
        "along_track_max_m": float(np.abs(along[follow]).max()),
        "along_track_rms_m": rms(along[follow]),
        "along_track_mean_m": float(np.mean(along[follow])),
        "distance_to_path_max_m": float(dist.max()),
        "distance_to_path_rms_m": rms(dist),
        "heading_error_max_deg": float(np.degrees(np.abs(heading_error[follow]).max())),
        "heading_error_rms_deg": float(np.degrees(rms(heading_error[follow]))),
        "speed_error_max_mps": float(np.abs(speed_error).max()),
        "speed_error_rms_mps": rms(speed_error),
        "yaw_acceleration_rms_deg_s2": float(np.degrees(rms(r_dot))),
        "thrust_energy_J": thrust_energy(forces_t[f_follow], forces[f_follow]),
        "duration_s": float(t_finish) if t_finish is not None else float("nan"),
        "final_position_error_m": float(np.linalg.norm(eta[-1, :2] - final_waypoint)),
        "depth_error_max_m": float(np.abs(eta[:, 2] - z_d).max()),
        "saturated_fraction": float(np.mean(saturated)),
        "max_thruster_force_N": float(np.abs(forces).max()),
    }
