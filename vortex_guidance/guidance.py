"""Maneuvering guidance (thesis sec. 6.2): path-variable dynamics and the references of (6.9)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vortex_common.angles import wrap_to_pi
from vortex_control.backstepping import PathReference

from .path import StepwisePath
from .speed import SpeedAssignment


class GuidanceError(ValueError):
    """Bad guidance parameters or input."""


@dataclass(frozen=True)
class GuidanceOutput:
    """One guidance evaluation.

    Attributes
    ----------
    ref : PathReference   what the controller needs (6.9) plus s_dot (6.4)
    s : float             global path variable s = i + theta
    i : int               active segment (0-based)
    theta : float         local path variable in [0, 1]
    omega : float         update-law term of (6.4)-(6.5) [1/s]
    u_d : float           desired speed along the path [m/s] (with the start ramp)
    finished : bool       s has reached the end of the path (the path variable is then held)
    moving : bool         the path variable moves (sigma = 1, not finished, not dwelling)
    """

    ref: PathReference
    s: float
    i: int
    theta: float
    omega: float
    u_d: float
    finished: bool
    moving: bool = True


class ManeuveringGuidance:
    """Path variable s with s_dot = v_s + omega (6.4) and the reference signals (6.9).

    The vehicle sets off from rest on the speed assignment's start ramp (a smooth activation
    sigma(t) of sec. 6.3), at the start and again after every hold: sigma = 0 (DP), a full stop
    at a waypoint and its dwell (``transition_speed_fraction`` 0, ``dwell_s``).

    Parameters
    ----------
    path : StepwisePath         the (growing) path
    speed : SpeedAssignment     v_s, v_s^s, v_s^t along it (6.3)
    mu : float                  gain of the unit-tangent gradient update law (6.5); 0 gives the
                                tracking update law omega = 0
    s0 : float                  initial path variable
    tau0 : float                time since the vehicle set off [s]; 0 = from rest, inf = at
                                speed (no start ramp)
    """

    def __init__(self, path: StepwisePath, speed: SpeedAssignment, mu: float, s0: float = 0.0,
                 tau0: float = 0.0) -> None:
        if not (math.isfinite(mu) and mu >= 0.0):
            raise GuidanceError(f"mu: must be a finite number >= 0, got {mu!r}")
        if not (math.isfinite(s0) and s0 >= 0.0):
            raise GuidanceError(f"s0: must be a finite number >= 0, got {s0!r}")
        if not tau0 >= 0.0:
            raise GuidanceError(f"tau0: must be >= 0, got {tau0!r}")
        self.path = path
        self.speed = speed
        self.mu = float(mu)
        self.s = float(s0)
        self.tau = float(tau0)        # time since setting off [s] (the start ramp's clock)
        self.dwell_left = 0.0         # time still to be held at a full stop [s]

    def with_path(self, path: StepwisePath, speed: SpeedAssignment) -> "ManeuveringGuidance":
        """The same guidance (s, the start ramp's clock, a dwell in progress) on a grown path."""
        g = ManeuveringGuidance(path, speed, self.mu, s0=self.s, tau0=self.tau)
        g.dwell_left = self.dwell_left
        return g

    @property
    def finished(self) -> bool:
        """True once s has reached the end of the current path."""
        return self.path.n_segments == 0 or self.s >= self.path.n_segments

    def reference(self, eta: np.ndarray, sigma: int = 1, scale: float = 1.0,
                  scale_dot: float = 0.0) -> GuidanceOutput:
        """References at the current s for vehicle pose ``eta`` = [x, y, psi] [m, m, rad].

        ``sigma`` in {0, 1} is the activation of sec. 6.3: 0 holds the path variable (DP), 1 lets
        it move. At the end of the path s is held there as if sigma were 0. ``scale`` >= 0 and
        ``scale_dot`` [1/s] scale the speed assignment (a smooth stop, :mod:`.modes`).
        """
        if sigma not in (0, 1):
            raise GuidanceError(f"sigma: must be 0 or 1, got {sigma!r}")
        if not math.isfinite(sum(eta.tolist())):   # NaN and inf propagate through the sum
            raise GuidanceError("non-finite vehicle pose")
        n = self.path.n_segments
        if n == 0:
            raise GuidanceError("the path has no segments yet")
        s = min(self.s, float(n))
        finished = s >= n
        active = 0 if finished or self.dwell_left > 0.0 else sigma
        i, theta = self.path.split(s)
        P, psi_d, psi_d_s, psi_d_s2 = self.path.reference(i, theta)  # P rows p, p^s, p^s2, p^s3
        xd, yd, xs, ys, xss, yss, _, _ = P.ravel().tolist()
        eta_d, eta_d_s, eta_d_s2 = np.array(((xd, yd, psi_d), (xs, ys, psi_d_s),
                                             (xss, yss, psi_d_s2)))
        # The start ramp (sigma(t) of sec. 6.3 from rest) times the caller's scale (a smooth
        # stop or a commanded speed, :mod:`.modes`), and the product rule for its rate.
        ramp, ramp_dot = self.speed.start_ramp(self.tau) if active else (0.0, 0.0)
        v_s, v_s_s, v_s_t = self.speed.evaluate_at(i, theta, P, sigma=active,
                                                   scale=scale * ramp,
                                                   scale_dot=scale_dot * ramp + scale * ramp_dot)
        u_d = v_s * math.hypot(xs, ys)   # v_s = sigma u_d / |p_d^s| (sec. 6.3)
        omega = 0.0
        if active and self.mu > 0.0:
            # (6.5): omega = mu (eta_d^s)^T (eta - eta_d) / |eta_d^s|. (The version in sec. 6.4,
            # mu (eta_d^s)^T R z2 / |eta_d^s|, is a typo: the omega term of V1_dot is
            # -z1^T R^T eta_d^s omega, so the gradient law uses R z1 = eta - eta_d, as here.)
            x, y, psi = eta.tolist()
            e_psi = wrap_to_pi(psi - psi_d)
            omega = (self.mu * (xs * (x - xd) + ys * (y - yd) + psi_d_s * e_psi)
                     / math.sqrt(xs * xs + ys * ys + psi_d_s * psi_d_s))
        ref = PathReference(eta_d=eta_d, eta_d_s=eta_d_s, eta_d_s2=eta_d_s2, v_s=v_s,
                            v_s_s=v_s_s, v_s_t=v_s_t, s_dot=v_s + omega)  # (6.20)
        return GuidanceOutput(ref=ref, s=s, i=i, theta=theta, omega=omega, u_d=u_d,
                              finished=finished, moving=bool(active))

    def advance(self, out: GuidanceOutput, dt: float) -> float:
        """Integrate s over ``dt`` [s] with the s_dot of ``out`` (forward Euler); returns the new s.

        s is kept in [0, n]: the path variable neither runs backwards past the start nor past
        the last waypoint, nor past a full stop: there it rests for the dwell, after which the
        start ramp begins again (as after any hold).
        """
        if not out.moving:
            self.tau = 0.0                                  # held: the next move is from rest
            if self.dwell_left > 0.0:
                self.dwell_left -= dt
                if self.dwell_left < 1e-9:                  # whole steps despite round-off
                    self.dwell_left = 0.0
            return self.s
        self.tau += dt
        s = max(out.s + out.ref.s_dot * dt, 0.0)
        stop = self.speed.stop_after(out.s)
        if s >= stop:
            s = float(stop)
            if stop < self.path.n_segments:                 # a full stop at an interior waypoint
                self.dwell_left = self.speed.params.dwell_s
                self.tau = 0.0
        self.s = min(s, float(self.path.n_segments))
        return self.s
