"""Guidance by control mode (thesis sec. 5.2.2, Fig. 5.4): path following in MANEUVER, a smooth
stop on the path in RISK_DP, station keeping at a commandable setpoint in DP.

The control-mode manager switches the mode; this module makes every switch bumpless: the
reference the controller receives (eta_d and the velocity it implies) never jumps.

- MANEUVER: the maneuvering guidance of :mod:`.guidance` on the current path, with the speed
  assignment scaled by g in [0, 1] (the commanded speed over u_max; 1 when none is commanded).
- RISK_DP: g ramps down to 0 (:class:`SpeedScale`, deceleration within the DP parameters'
  ``risk_deceleration``: a risk stops harder than a_max, the ramps' bound), so the vehicle
  stops on the path; when MANEUVER comes back g ramps up again and the path continues from the
  same path variable. While holding (no path running) RISK_DP stops the setpoint motion.
- DP (the thesis's "normal DP", meant for zero speed): the path variable stops at once and the
  vehicle holds the reference where it is, or moves to the commanded setpoint (position, depth,
  heading) through :class:`DpReferenceModel`. A DP that comes while the vehicle still moves along
  the path (an abort) first stops it as RISK_DP does, so that it stays bumpless. A path that DP
  stopped is over: MANEUVER then waits for a new path generation (so a mode change that overtakes
  the new path on the way does not resume the old one).

While holding, the reference is a trajectory in time, which the control law of sec. 6.4 takes
when the path variable is time itself: s = t, so eta_d^s = d eta_d/dt, eta_d^{s^2} = d^2 eta_d/dt^2,
v_s = s_dot = 1, v_s^s = v_s^t = 0; (6.16) then gives alpha1 = -K1~ z1 + R^T eta_d_dot and (6.19)
the feedforward of eta_d_ddot. With a constant setpoint this is the same wrench as the path held
with sigma = 0 (every term with v_s or s_dot vanishes either way).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vortex_common.angles import wrap_to_pi
from vortex_common.control_modes import ControlMode
from vortex_control.backstepping import PathReference

from .guidance import GuidanceError, GuidanceOutput, ManeuveringGuidance
from .path import SEGMENTS_PER_STEP, PathFeed, StepwisePath
from .speed import SpeedAssignment, SpeedParams

#: The control modes (the strings of /supervisor/control_mode).
MANEUVER, DP, RISK_DP = ControlMode.MANEUVER, ControlMode.DP, ControlMode.RISK_DP
MODES = tuple(ControlMode)

#: A speed scale this close to 0 counts as stopped.
_STOPPED = 1e-9


@dataclass(frozen=True)
class DpParams:
    """Reference model of DP setpoint changes.

    Attributes
    ----------
    omega : float        natural frequency of the critically damped model [rad/s] (> 0)
    speed_max : float    limit on the horizontal speed of the reference [m/s] (> 0)
    yaw_rate_max : float limit on the reference's yaw rate [rad/s] (> 0)
    risk_deceleration : float  deceleration of the RISK_DP stop [m/s^2] (> 0)
    """

    omega: float = 0.6
    speed_max: float = 0.25
    yaw_rate_max: float = 0.35
    risk_deceleration: float = 0.8

    def __post_init__(self) -> None:
        for name in ("omega", "speed_max", "yaw_rate_max", "risk_deceleration"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v)
                                                                             and v > 0.0):
                raise GuidanceError(f"dp.{name}: must be a finite number > 0, got {v!r}")


class SpeedScale:
    """The speed scale g(t) in [0, 1] of the speed assignment, v_s = g u_d / |p_d^s|.

    A new target starts a cubic Hermite ramp from the current value and rate to the target at
    rate 0, so g and g_dot are continuous (v_s has no jump, v_s^t = g_dot u_d / |p'| is
    bounded). A ramp over |dg| lasts T = 1.6 |dg| u / a_max (at least ``min_duration``), with u
    the desired speed now (at most u_max): the peak 3/2 |dg| / T of a ramp from rest then
    keeps the deceleration u g_dot within a_max.

    Parameters
    ----------
    u_max, a_max : float   cruise speed [m/s] and acceleration bound [m/s^2] (> 0)
    value : float          initial g
    """

    def __init__(self, u_max: float, a_max: float, value: float = 1.0,
                 min_duration: float = 0.5) -> None:
        self._u_max = float(u_max)
        self._k = 1.6 / float(a_max)      # 1.5 would reach a_max exactly: keep a margin
        self._min = float(min_duration)
        self._v0 = self._v = float(value)
        self._m0 = self._rate = 0.0
        self._target = self._v
        self._T = 0.0
        self._tau = 0.0                        # time into the current ramp [s]

    @property
    def value(self) -> float:
        """g."""
        return self._v

    @property
    def rate(self) -> float:
        """dg/dt [1/s]."""
        return self._rate

    @property
    def target(self) -> float:
        return self._target

    @property
    def settled(self) -> bool:
        """Whether g has reached its target."""
        return self._tau >= self._T

    def set_target(self, target: float, speed: float | None = None,
                   accel: float | None = None) -> None:
        """Ramp to ``target`` in [0, 1] from where g is now; ``speed`` [m/s] is the unscaled
        desired speed along the path now (None: u_max), which with the acceleration bound
        (``accel`` [m/s^2], None: a_max) sets how fast the ramp may go."""
        target = min(max(float(target), 0.0), 1.0)
        if target == self._target:
            return
        u = self._u_max if speed is None else min(max(float(speed), 0.0), self._u_max)
        k = self._k if accel is None else 1.6 / float(accel)
        self._target = target
        self._v0, self._m0 = self._v, self._rate
        self._T = max(k * u * abs(target - self._v), self._min)
        self._tau = 0.0
        if target == self._v and self._rate == 0.0:
            self._T = 0.0

    def advance(self, dt: float) -> None:
        """Move the ramp on by ``dt`` [s]."""
        if self._tau >= self._T:
            self._v, self._rate = self._target, 0.0
            return
        self._tau = min(self._tau + dt, self._T)
        x = self._tau / self._T
        d, T, m0 = self._target - self._v0, self._T, self._m0
        # Hermite basis: h01 = 3x^2 - 2x^3 (value to target), h11 = x - 2x^2 + x^3 (start rate).
        self._v = self._v0 + d * (3 * x * x - 2 * x ** 3) + m0 * T * (x - 2 * x * x + x ** 3)
        self._rate = d * (6 * x - 6 * x * x) / T + m0 * (1 - 4 * x + 3 * x * x)
        if self._tau >= self._T:
            self._v, self._rate = self._target, 0.0
        self._v = min(max(self._v, 0.0), 1.0)


class DpReferenceModel:
    """Reference trajectory from the held pose to a DP setpoint [x, y, psi].

    eta_r'' = omega^2 (eta_t - eta_r) - 2 omega eta_r' (critically damped, per axis, the heading
    error taken the short way round), with the horizontal speed held within ``speed_max`` and
    the yaw rate within ``yaw_rate_max``; semi-implicit Euler at the control period, and the
    acceleration reported is the one the next step applies (so the feedforward matches the
    motion exactly).

    Parameters
    ----------
    params : DpParams
    eta0 : (3,) array_like   initial reference [x, y, psi] [m, m, rad], at rest
    """

    def __init__(self, params: DpParams, eta0) -> None:
        self.params = params
        self.eta = np.array(eta0, dtype=float)
        self.eta_dot = np.zeros(3)
        self.target = self.eta.copy()

    def retarget(self, target) -> None:
        """Move towards ``target`` [x, y, psi] from here."""
        t = np.array(target, dtype=float)
        # Keep the target's heading on the branch of the reference's (unwrapped) heading.
        t[2] = self.eta[2] + wrap_to_pi(t[2] - self.eta[2])
        self.target = t

    def stop(self) -> None:
        """Come to rest where the reference is (it brakes through the model's dynamics)."""
        self.target = self.eta.copy()

    def _next_velocity(self, dt: float) -> np.ndarray:
        w = self.params.omega
        e = self.target - self.eta
        v = self.eta_dot + dt * (w * w * e - 2.0 * w * self.eta_dot)
        speed = math.hypot(v[0], v[1])
        if speed > self.params.speed_max:
            v[:2] *= self.params.speed_max / speed
        v[2] = min(max(v[2], -self.params.yaw_rate_max), self.params.yaw_rate_max)
        return v

    def reference(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(eta_r, eta_r_dot, eta_r_ddot) now, the acceleration being that of the next ``dt``."""
        return self.eta.copy(), self.eta_dot.copy(), (self._next_velocity(dt) - self.eta_dot) / dt

    def advance(self, dt: float) -> None:
        v = self._next_velocity(dt)
        self.eta = self.eta + dt * v
        self.eta_dot = v

    @property
    def at_rest(self) -> bool:
        """At the target and not moving (to 1 mm, 1 mrad)."""
        e = self.target - self.eta
        return bool(np.all(np.abs(e) < 1e-3) and np.all(np.abs(self.eta_dot) < 1e-3))


@dataclass(frozen=True)
class ModeOutput:
    """One evaluation of :class:`ModeGuidance`.

    ref : PathReference for the control law; z_d : commanded depth [m]; s : path variable
    (held while holding); u_d : desired speed along the reference [m/s]; omega : update-law term
    [1/s]; finished : no path is being followed (at its end, stopped by DP, or none yet);
    holding : the reference is the DP hold / setpoint trajectory; path : which path (a counter
    of :meth:`ModeGuidance.set_path` calls that started a new one) ``s`` belongs to; guidance :
    the path-following output it came from (None while holding).
    """

    ref: PathReference
    z_d: float
    s: float
    u_d: float
    omega: float
    finished: bool
    holding: bool
    path: int = 0
    guidance: GuidanceOutput | None = None


class ModeGuidance:
    """The guidance of every control mode: path following, smooth stops, DP setpoints.

    Parameters
    ----------
    speed : SpeedParams    speed assignment (u_max, a_max, ...) of every path
    mu : float             gain of the unit-tangent gradient update law (6.5); 0 = tracking
    dp : DpParams          reference model of setpoint changes
    dt : float             control period [s] (the DP model's step)
    mode : str             initial mode (MANEUVER, DP or RISK_DP)

    Use: :meth:`set_path`, :meth:`set_mode`, :meth:`set_speed`, :meth:`set_setpoint` as the inputs
    change; then per control step ``out = reference(eta)`` and, one step later,
    ``advance(out, dt)`` before the next reference (forward Euler, as the in-process loop and the
    guidance node both do).
    """

    def __init__(self, speed: SpeedParams, mu: float, dp: DpParams = DpParams(),
                 dt: float = 0.02, mode: str = MANEUVER) -> None:
        if mode not in MODES:
            raise GuidanceError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        self.speed_params = speed
        self.mu = float(mu)
        self.dp_params = dp
        self.dt = float(dt)
        self.mode = mode
        self.depth: float | None = None            # the path's depth
        self._g: ManeuveringGuidance | None = None
        self._consumed = False                     # the path was stopped by DP: over
        self._scale = SpeedScale(speed.u_max, speed.a_max, value=1.0)
        self._speed_fraction = 1.0                 # commanded speed / u_max
        self._hold: DpReferenceModel | None = None
        self._setpoint: np.ndarray | None = None   # pending DP target [x, y, psi]
        self._setpoint_z: float | None = None
        self._hold_z: float | None = None
        self._stopping = False                     # DP came while moving: stopping first
        self._last: ModeOutput | None = None
        self._path_id = 0
        self._feed: PathFeed | None = None          # the path, built as s comes near

    # ------------------------------------------------------------------ inputs
    @property
    def path(self) -> StepwisePath | None:
        return self._g.path if self._g is not None else None

    @property
    def s(self) -> float:
        return self._g.s if self._g is not None else 0.0

    def set_path(self, path: StepwisePath | PathFeed, depth: float, keep_s: bool = False) -> None:
        """A new path (``keep_s`` False: a new generation, s = 0) or the current one grown
        (``keep_s`` True: the same path variable). A :class:`~.path.PathFeed` is built
        :data:`~.path.SEGMENTS_PER_STEP` segments per reference ahead of s (a long waypoint list
        never holds up the control cycle); grow it with its ``append``."""
        self._feed = path if isinstance(path, PathFeed) else None
        if self._feed is not None:
            path = self._feed.path
            self._feed.extend(self.s if keep_s else 0.0, self.speed_params.horizon_m,
                              SEGMENTS_PER_STEP)
        speed = SpeedAssignment(self.speed_params, path)
        if keep_s and self._g is not None:
            self._g = self._g.with_path(path, speed)     # s, the start ramp, a dwell go on
        else:
            self._g = ManeuveringGuidance(path, speed, self.mu)
        self.depth = float(depth)
        if not keep_s:
            self._path_id += 1
            self._consumed = False
            self._setpoint = None       # a setpoint belongs to the hold before this path
            self._setpoint_z = None

    def set_mode(self, mode: str) -> None:
        """Switch the control mode; the reference changes over smoothly (see the module notes)."""
        if mode not in MODES:
            raise GuidanceError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        self.mode = mode
        if mode == MANEUVER:
            self._stopping = False
            self._scale.set_target(self._speed_fraction)
        elif mode == RISK_DP:
            self._scale.set_target(0.0, self._unscaled_speed(), self.dp_params.risk_deceleration)
            if self._hold is not None:
                self._hold.stop()
        else:  # DP
            if self._hold is None and self._following() and not self._at_rest():
                self._stopping = True
                self._scale.set_target(0.0, self._unscaled_speed())
            elif self._hold is not None and self._setpoint is not None:
                self._hold.retarget(self._setpoint)

    def set_speed(self, u: float) -> None:
        """Commanded cruise speed [m/s] (limited to u_max): the speed scale ramps to u / u_max."""
        if not (math.isfinite(u) and u >= 0.0):
            raise GuidanceError(f"speed: must be a finite number >= 0, got {u!r}")
        self._speed_fraction = min(float(u) / self.speed_params.u_max, 1.0)
        if self.mode == MANEUVER:
            self._scale.set_target(self._speed_fraction)

    def set_setpoint(self, x: float, y: float, psi: float, z: float | None = None) -> None:
        """DP setpoint [m, m, rad] and depth [m] (None: keep the depth). Applied while holding
        (DP); kept for the next hold if it comes before; dropped by a new path generation."""
        v = (x, y, psi) + (() if z is None else (z,))
        if not all(math.isfinite(c) for c in v):
            raise GuidanceError(f"setpoint: must be finite, got {v}")
        self._setpoint = np.array([x, y, psi], dtype=float)
        self._setpoint_z = None if z is None else float(z)
        if self._hold is not None and self.mode == DP:
            self._hold.retarget(self._setpoint)
            if z is not None:
                self._hold_z = float(z)

    # ------------------------------------------------------------------ state
    def _following(self) -> bool:
        return self._g is not None and not self._consumed

    def _unscaled_speed(self) -> float | None:
        """The desired speed along the path now before the scale [m/s] (None: unknown)."""
        last, g = self._last, self._scale.value
        if last is None or last.holding or g <= _STOPPED:
            return None
        return last.u_d / g

    def _at_rest(self) -> bool:
        g = self._g
        return g is None or g.finished or self._scale.value <= _STOPPED

    def _start_hold(self, eta: np.ndarray, z: float) -> None:
        """Hold from the last reference (continuous), or from the vehicle's pose at the start."""
        if self._last is not None:
            pose, z = self._last.ref.eta_d, self._last.z_d
        else:
            pose = np.asarray(eta, dtype=float)
        self._hold = DpReferenceModel(self.dp_params, pose)
        self._hold_z = z
        if self._g is not None:
            self._consumed = True
        self._stopping = False
        if self._setpoint is not None and self.mode == DP:
            self._hold.retarget(self._setpoint)
            if self._setpoint_z is not None:
                self._hold_z = self._setpoint_z

    @property
    def ready(self) -> bool:
        """Whether :meth:`reference` can answer: a path to follow, a mode that holds, or a
        reference given before (MANEUVER before the first path has nothing to give)."""
        return self._following() or self.mode != MANEUVER or self._last is not None

    # ------------------------------------------------------------------ output
    def reference(self, eta: np.ndarray, z: float = 0.0) -> ModeOutput:
        """The reference for the vehicle pose ``eta`` = [x, y, psi] [m, m, rad].

        ``z`` [m] is the vehicle's depth, the depth held before any path or setpoint. Raises
        GuidanceError in MANEUVER before the first path (nothing to follow or hold yet).
        """
        if self._feed is not None and self._g is not None:
            self._feed.extend(self._g.s, self.speed_params.horizon_m, SEGMENTS_PER_STEP)
        if self._hold is not None:
            if self.mode == MANEUVER and self._following():
                self._hold = None                      # a new path: follow it from s = 0
        elif not self._following():
            if self.mode == MANEUVER and self._last is None:
                raise GuidanceError("no path to follow yet")
            self._start_hold(eta, z)
        elif self.mode == DP and not self._stopping and self._at_rest():
            self._start_hold(eta, z)
        if self._hold is not None:
            return self._hold_output()
        out = self._g.reference(eta, sigma=1, scale=self._scale.value,
                                scale_dot=self._scale.rate)
        o = ModeOutput(ref=out.ref, z_d=self.depth, s=out.s, u_d=out.u_d, omega=out.omega,
                       finished=out.finished, holding=False, path=self._path_id, guidance=out)
        self._last = o
        return o

    def _hold_output(self) -> ModeOutput:
        eta_r, eta_r_dot, eta_r_ddot = self._hold.reference(self.dt)
        ref = PathReference(eta_d=eta_r, eta_d_s=eta_r_dot, eta_d_s2=eta_r_ddot, v_s=1.0,
                            v_s_s=0.0, v_s_t=0.0, s_dot=1.0)
        z = self._hold_z if self._hold_z is not None else (self.depth or 0.0)
        o = ModeOutput(ref=ref, z_d=z, s=self.s, u_d=math.hypot(eta_r_dot[0], eta_r_dot[1]),
                       omega=0.0, finished=True, holding=True, path=self._path_id)
        self._last = o
        return o

    def advance(self, out: ModeOutput, dt: float) -> None:
        """Integrate over ``dt`` [s] from the output ``out`` of the last step."""
        if out.holding:
            if self._hold is not None:
                self._hold.advance(dt)
            return
        if self._g is not None and out.path == self._path_id:
            # The path variable with the scaled speed assignment (6.4), forward Euler, and the
            # guidance's own clocks (start ramp, dwell); not when ``out`` was on a path that a
            # new one has replaced since (that starts at s = 0).
            self._g.advance(out.guidance, dt)
        self._scale.advance(dt)
        if self._stopping and self._scale.value <= _STOPPED and self._scale.settled:
            self._stopping = False                 # stopped: the next reference holds
