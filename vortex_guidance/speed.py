"""Speed assignment u_d(s) and path speed v_s(t, s) along a stepwise path (thesis sec. 6.3).

The thesis ramps u_d with tanh in the path variable s and finds the gain k_beta = |p_d^s| a_bar /
u_bar^2 from a_bar = k_beta u_bar^2 / |p_d^s|. That k_beta is constant only if |p_d^s| is, which a
septic segment's is not. Here u_d is built on the arc length l(s) instead: du_d/dt = u_d du_d/dl,
so one constant k = a_bar / u_bar^2 [1/m] gives the same bound everywhere on the path.

The thesis's ramps start at u_0 = u_bar tanh(k lambda) > 0 (its shift lambda keeps s from
sticking at s = 0) and end at the same speed, from which u_d drops to zero when s reaches the
end: a step of u_0 at both ends. Here the first u_0 is a short ramp in time (the activation
sigma(t, s) of sec. 6.3 made smooth) and the last u_0 a short braking curve in arc length, each
at 0.6 a_bar, so u_d starts and ends at rest within the bound. A full stop at the interior
waypoints (rho = 0, sec. 7.1.2: "stopping ... at path segment transitions") is that stop and
start at each of them, with a dwell in between.
"""
from __future__ import annotations

import bisect
import math
import numbers
from dataclasses import dataclass

import numpy as np

from .path import StepwisePath

__all__ = ["SpeedError", "SpeedParams", "SpeedAssignment"]

#: |x| beyond which sech^2(x) < 2e-17 and a waypoint dip is skipped (exactly 1 to rounding).
_DIP_CUTOFF = 20.0
#: Acceleration of the start ramp and the final braking curve in units of a_bar: with the tanh
#: ramps' own peak of 2/(3 sqrt 3) = 0.385 a_bar on top, the sum stays within a_bar.
_END_FRACTION = 0.6
#: Distance to a stop [m] below which the braking curve's slope (infinite at the stop) is held.
_BRAKE_FLOOR_M = 1e-7


class SpeedError(ValueError):
    """A speed-assignment parameter or input is out of range; the message names it."""


@dataclass(frozen=True)
class SpeedParams:
    """Parameters of the speed assignment (thesis sec. 6.3 and the path-B fix of sec. 7.1.2).

    Attributes
    ----------
    u_max : float
        u_bar, the cruise speed > 0 [m/s] (u_{d,max} of sec. 7.1).
    a_max : float
        a_bar, the acceleration bound of the ramps > 0 [m/s^2] (u_dot_{d,max} of sec. 7.1).
    ramp_offset_m : float
        l0 >= 0 [m], the thesis's shift "lambda << 1" that keeps u_d(0) > 0 so that s does not
        stay stuck at s = 0 (with 0, only the update law omega can move s off the start).
    transition_speed_fraction : float
        rho in [0, 1]: u_d dips to rho u_bar at each interior waypoint (1 = no slowdown); 0 is a
        full stop there (the stop and start ramps of the ends), held for ``dwell_s``. The
        thesis's remedies for the sharp turns of path B (sec. 7.1.2).
    dwell_s : float
        Time held at rest at each interior waypoint with a full stop [s] (>= 0; only with rho 0).
    """

    u_max: float
    a_max: float
    ramp_offset_m: float = 0.05
    transition_speed_fraction: float = 1.0
    dwell_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("u_max", "a_max", "ramp_offset_m", "transition_speed_fraction", "dwell_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise SpeedError(f"{name}: expected a finite number, got {v!r}")
        if self.u_max <= 0.0:
            raise SpeedError(f"u_max: must be > 0 [m/s], got {self.u_max}")
        if self.a_max <= 0.0:
            raise SpeedError(f"a_max: must be > 0 [m/s^2], got {self.a_max}")
        if self.ramp_offset_m < 0.0:
            raise SpeedError(f"ramp_offset_m: must be >= 0 [m], got {self.ramp_offset_m}")
        if not 0.0 <= self.transition_speed_fraction <= 1.0:
            raise SpeedError("transition_speed_fraction: must be in [0, 1] (0 = a full stop at "
                             f"the waypoints), got {self.transition_speed_fraction}")
        if self.dwell_s < 0.0:
            raise SpeedError(f"dwell_s: must be >= 0 [s], got {self.dwell_s}")
        if self.dwell_s > 0.0 and self.transition_speed_fraction != 0.0:
            raise SpeedError("dwell_s: a dwell needs a full stop (transition_speed_fraction 0), "
                             f"got transition_speed_fraction {self.transition_speed_fraction}")

    @property
    def k(self) -> float:
        """k = a_bar / u_bar^2 [1/m], the ramp gain per metre of arc length."""
        return self.a_max / (self.u_max * self.u_max)

    @property
    def horizon_m(self) -> float:
        """Arc length [m] beyond which the end of the path and the waypoint dips do not change
        u_d to rounding (k x >= 20: tanh(k x) = 1 and sech^2(k x) < 2e-17; the braking curve
        before a stop acts within 20 x_f, millimetres): how far ahead the path must be built
        for the references to be those of the whole path."""
        return _DIP_CUTOFF / self.k

    @property
    def full_stops(self) -> bool:
        """True when the vehicle stops at every interior waypoint (rho = 0)."""
        return self.transition_speed_fraction == 0.0


class SpeedAssignment:
    """u_d(s) and v_s = sigma u_d / |p_d^s| on a :class:`StepwisePath` (thesis sec. 6.3).

    With l the arc length from the start, k = a_bar / u_bar^2, and the current leg running from
    l_a to l_b (the start or a full stop, to the next full stop or the end of the path, length
    L_leg = l_b - l_a),

        u_d = u_bar tanh(k (l - l_a + l0)) tanh(k (l_b - l + l0)) B(l_b - l)
              prod_w [1 - (1 - rho) sech^2(k (l - l_w))]

    over the interior waypoints w at arc length l_w (dips, 0 < rho < 1). The start and stop ramps
    are the thesis's two tanh branches; their product is smooth (C-infinity), where the thesis
    switches between them. For one ramp du_d/dt = u_d du_d/dl = a_bar tanh(x) sech^2(x) peaks at
    2/(3 sqrt 3) a_bar = 0.385 a_bar: the thesis's bound a_bar = k u_bar^2 / |p_d^s| multiplies
    the peaks of u_d and du_d/ds, which occur at different places, so the ramps are conservative
    by that factor. A dip's peak is below 0.38 a_bar for every rho.

    The ramps alone leave u_d = u_0 = u_bar tanh(k l0) at both ends of a leg. The braking curve
    B(x) = sqrt(1 - exp(-2 x / x_f)), x_f = u_0^2 / (0.6 a_bar), takes the last u_0 down to
    rest at 0.6 a_bar, reaching the stop in finite time (a few mm; its slope is infinite at the
    stop and held at 1e-7 m); the first u_0 is the time ramp :meth:`start_ramp`, applied by the
    guidance as the speed scale of :meth:`evaluate`. The path may grow after construction; what
    depends on the length and the waypoints is recomputed when its segment count changes.

    Parameters
    ----------
    params : SpeedParams
    path : StepwisePath
    """

    def __init__(self, params: SpeedParams, path: StepwisePath) -> None:
        if not isinstance(params, SpeedParams):
            raise SpeedError(f"params: expected SpeedParams, got {type(params).__name__}")
        if not isinstance(path, StepwisePath):
            raise SpeedError(f"path: expected StepwisePath, got {type(path).__name__}")
        self._params = params
        self._path = path
        self._u_bar = float(params.u_max)
        self._k = float(params.k)
        self._l0 = float(params.ramp_offset_m)
        self._dip = 1.0 - float(params.transition_speed_fraction)  # 1 - rho
        u0 = self._u_bar * math.tanh(self._k * self._l0)
        a_end = _END_FRACTION * float(params.a_max)
        self._x_f = u0 * u0 / a_end                    # braking distance scale [m]
        self._start_rate = a_end / u0 if u0 > 0.0 else math.inf   # of the start ramp [1/s]
        self._n_seen = -1
        self._L = 0.0
        self._l_w: list[float] = []
        self._legs: list[float] = []

    @property
    def params(self) -> SpeedParams:
        return self._params

    @property
    def path(self) -> StepwisePath:
        return self._path

    def _refresh(self) -> None:
        n = self._path.n_segments
        if n != self._n_seen:
            self._L = self._path.total_length
            interior = self._path.waypoint_lengths[1:-1].tolist()
            # Interior waypoints are dips for 0 < rho < 1, leg ends for rho = 0.
            self._l_w = interior if 0.0 < self._dip < 1.0 else []
            self._legs = [0.0] + (interior if self._dip == 1.0 else []) + [self._L]
            self._n_seen = n

    @property
    def total_length(self) -> float:
        """L [m], the arc length the last stop ramp aims at."""
        self._refresh()
        return self._L

    def stop_after(self, s: float) -> int:
        """The path variable of the next stop after ``s``: the next interior waypoint with full
        stops (rho = 0), else the end of the path n (stops are at waypoints: whole numbers)."""
        n = self._path.n_segments
        if not self._params.full_stops:
            return n
        return min(int(math.floor(s)) + 1, n)

    def start_ramp(self, tau: float) -> tuple[float, float]:
        """The start from rest as a speed scale: sigma = tanh(0.6 a_bar tau / u_0), its rate.

        ``tau`` >= 0 is the time since the vehicle set off [s]. It takes u_d from 0 to the u_0
        the ramps start at within about u_0 / a_bar (0.1 s at the defaults) instead of a step;
        with l0 = 0 there is nothing to ramp (sigma = 1).

        Returns
        -------
        sigma : float       in [0, 1]
        sigma_dot : float   [1/s]
        """
        if math.isinf(self._start_rate):
            return 1.0, 0.0
        th = math.tanh(self._start_rate * max(tau, 0.0))
        return th, self._start_rate * (1.0 - th * th)

    def profile(self, ell: float) -> tuple[float, float]:
        """u_d and du_d/dl as functions of the arc length l [m] (clamped to [0, L]).

        At a full stop itself the profile is that of the leg starting there (the start ramp in
        time takes the vehicle off it); just before it, it falls to zero.

        Returns
        -------
        u_d : float      desired speed [m/s], in [0, u_bar]
        du_dl : float    du_d/dl [1/s]
        """
        self._refresh()
        k, l0 = self._k, self._l0
        ell = min(max(float(ell), 0.0), self._L)
        legs = self._legs
        j = bisect.bisect_right(legs, ell)
        if j >= len(legs):                     # at the end of the path: at rest
            return 0.0, 0.0
        l_a, l_b = legs[j - 1], legs[j]
        # Start and stop ramps, sec. 6.3 (u_d(s) cases). The thesis switches from
        # tanh(k(s + lambda)) to tanh(k(1 + lambda - s)) at s = (1 - lambda)/2, but the two
        # branches are equal only at s = 1/2, so as printed u_d jumps there (a typo). The
        # product below needs no switch and is smooth everywhere.
        ta = math.tanh(k * (ell - l_a + l0))
        tb = math.tanh(k * (l_b - ell + l0))
        u = ta * tb
        du = k * (1.0 - ta * ta) * tb - k * ta * (1.0 - tb * tb)
        if self._x_f > 0.0:
            # Braking curve B(x) = sqrt(1 - exp(-2 x / x_f)) over the last u_0 before the stop,
            # dB/dl = -exp(-2 x / x_f) / (x_f B); x_f is mm, so B = 1 to rounding beyond 20 x_f.
            x = l_b - ell
            if x < 20.0 * self._x_f:
                B = math.sqrt(-math.expm1(-2.0 * x / self._x_f))
                xb = max(x, _BRAKE_FLOOR_M)
                Bb = math.sqrt(-math.expm1(-2.0 * xb / self._x_f))
                dB = -math.exp(-2.0 * xb / self._x_f) / (self._x_f * Bb)
                u, du = u * B, du * B + u * dB
        if self._l_w:
            # Waypoint dips (sec. 7.1.2): D = 1 - (1 - rho) sech^2(x), x = k (l - l_w),
            # dD/dl = 2 k (1 - rho) sech^2(x) tanh(x). Only dips within the cutoff matter.
            lw = self._l_w
            lo = bisect.bisect_left(lw, ell - _DIP_CUTOFF / k)
            hi = bisect.bisect_right(lw, ell + _DIP_CUTOFF / k)
            for w in lw[lo:hi]:
                x = k * (ell - w)
                th = math.tanh(x)
                sech2 = 1.0 - th * th
                D = 1.0 - self._dip * sech2
                dD = 2.0 * k * self._dip * sech2 * th
                u, du = u * D, du * D + u * dD
        return self._u_bar * u, self._u_bar * du

    def u_d(self, s: float) -> tuple[float, float]:
        """Desired speed along the path at the path variable s.

        Returns
        -------
        u_d : float     [m/s]
        u_d_s : float   u_d^s = du_d/ds = (du_d/dl) |p_d^s| [m/s per unit s]
        """
        i, theta = self._path.split(s)
        E = self._path.evaluate(i, theta)
        speed = math.hypot(E[1, 0], E[1, 1])
        u, du_dl = self.profile(self._path.length_at_segment(i, theta))
        return u, du_dl * speed

    def evaluate(self, s: float, sigma: int = 1, scale: float = 1.0,
                 scale_dot: float = 0.0) -> tuple[float, float, float]:
        """The speed assignment v_s(t, s) = sigma scale u_d / |p_d^s| and its partials (6.9).

        Parameters
        ----------
        s : float
            Path variable (clamped to [0, n]).
        sigma : {0, 1}
            Activation sigma(t, s): 0 holds the path variable, 1 moves it.
        scale : float
            Speed scale >= 0: the smooth activation sigma(t) (:meth:`start_ramp` when setting
            off; 1 = the assignment as designed).
        scale_dot : float
            Time derivative of ``scale`` [1/s].

        Returns
        -------
        v_s : float     [unit s / s]
        v_s_s : float   v_s^s = dv_s/ds = sigma scale (u_d^s / |p'| - u_d (p'.p'') / |p'|^3) [1/s]
        v_s_t : float   v_s^t = sigma scale_dot u_d / |p'| [unit s / s^2]
        """
        if sigma != 0 and sigma != 1:
            raise SpeedError(f"sigma: must be 0 or 1, got {sigma!r}")
        if not (math.isfinite(scale) and scale >= 0.0):
            raise SpeedError(f"scale: must be a finite number >= 0, got {scale!r}")
        if not math.isfinite(scale_dot):
            raise SpeedError(f"scale_dot: must be finite, got {scale_dot!r}")
        i, theta = self._path.split(s)
        return self.evaluate_at(i, theta, self._path.evaluate(i, theta), sigma, scale, scale_dot)

    def evaluate_at(self, i: int, theta: float, E: np.ndarray, sigma: int = 1, scale: float = 1.0,
                    scale_dot: float = 0.0) -> tuple[float, float, float]:
        """:meth:`evaluate` at segment ``i``, ``theta``, given ``E = path.evaluate(i, theta)``.

        For the guidance, which has evaluated the path already; sigma, scale and scale_dot are
        not re-checked here.
        """
        _, _, x1, y1, x2, y2, _, _ = E.ravel().tolist()
        speed = math.hypot(x1, y1)                      # |p_d^s| [m per unit s]
        u, du_dl = self.profile(self._path.length_at_segment(i, theta))
        g = sigma * scale
        # |p'|^s = p'.p''/|p'| and u_d^s = du_d/dl |p'|, so
        # d/ds (u_d/|p'|) = du_d/dl - u_d (p'.p'') / |p'|^3.
        v_s = g * u / speed
        v_s_s = g * (du_dl - u * (x1 * x2 + y1 * y2) / (speed * speed * speed))
        v_s_t = sigma * scale_dot * u / speed
        return v_s, v_s_s, v_s_t
