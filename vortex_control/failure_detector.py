"""Detection of thruster failures nobody reported, from the mismatch between the commanded forces
and the observed motion (no ROS).

The vehicle model (4.9) M nu_dot + D nu + g(eta) = T f + b, integrated over short windows of
odometry, gives the wrench that acted; the commanded forces through the thruster lag give the
forces that should have acted, f_hat. Their difference, the residual r, is tested against
hypotheses (a generalised likelihood ratio test, Basseville & Nikiforov 1993, ch. 4):

- H0, all thrusters healthy: r = b + gamma (T f_hat - g) (a bias: a current, a tether,
  buoyancy; and a model error: with the plant's M and D (1 + alpha) times the model's, eq. (7.1),
  the residual is exactly -alpha / (1 + alpha) (T f - g(eta)) + b / (1 + alpha), one gain on
  what drives the motion, acting on every thruster alike),
- H_j, thruster j failed: the same plus T_j (alpha_j f_hat_j + c_j), it follows its command with
  the wrong gain (dead: alpha_j = -1) or not at all (stuck: alpha_j = -1, c_j its push).

b and gamma are fitted over a long memory (``bias_memory_s``, before each test): a failure is a
change, they are what stays (and they stop learning while one thruster stands out, so that they
do not absorb its failure). On what the bias leaves, each H_j is fitted
by weighted least squares with exponential forgetting (``memory_s``); D_j = RSS_0 - RSS_j is
chi-square with 2 degrees of freedom under H0 (noise model: ``velocity_noise`` and
``residual_floor``). Thruster j is declared failed when D_j is large, clearly larger than every
other D_k (isolation: the Manta's four horizontal columns sum to zero, so the direction of the
residual alone does not say which one failed, its time course does), and how it follows its
command relative to the others, 1 + alpha_j / (1 + gamma), is below the threshold, for
``confirm_s`` (a push c_j alone proves nothing: a current changing along T_j looks the same).
A thruster is only judged while it is commanded (an idle thruster's failure shows
once it is used, and does not matter before). A failed thruster (found here or reported) is not
commanded any more; whatever it still pushes is a constant the bias absorbs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.linalg import _umath_linalg

try:                                    # np.einsum without its Python wrapper (same kernel)
    from numpy._core.multiarray import c_einsum as _einsum
except ImportError:                     # numpy < 2
    _einsum = np.einsum

from vortex_common.model import restoring_coefficients, restoring_terms

from .vehicle import VehicleParams

#: Odometry further apart than this starts a new residual window (the step model needs the
#: commanded forces held between two odometry messages) [s].
MAX_GAP_S = 0.5
#: Prior standard deviations of a thruster's gain error and push [N] (a weak ridge that keeps
#: every fit well posed).
PRIOR_SIGMA = (2.0, 50.0)
#: ... and of the bias [N, N m] and the common gain error of the long memory.
LONG_PRIOR = np.diag(1.0 / np.array([50.0] * 6 + [1.0]) ** 2)


class DetectorError(ValueError):
    """A bad detector parameter or input."""


#: The allocator node's parameter of each setting (the tuning file names them so).
_FIELD = {"threshold": "detection_threshold", "confirm_s": "detection_confirm_s",
          "min_force": "detection_min_force_N"}


@dataclass(frozen=True)
class DetectorParams:
    """Tuning of :class:`FailureDetector`.

    threshold : relative effectiveness below which a thruster counts as failed (1 healthy,
        0 dead or stuck)
    confirm_s : how long the decision must hold [s]
    min_force : a thruster is judged only while its recent RMS command is at least this [N]
    velocity_noise : standard deviation of the odometry's linear and angular velocity [m/s,
        rad/s]; with ``residual_floor`` [N, N m] (model error, lag mismatch) the noise of the
        residual the test expects
    window_s : the residual is integrated over windows this long [s]
    memory_s : time constant of the exponential forgetting of the failure fits [s]
    bias_memory_s : ... of the bias estimate [s]
    significance : D_j above which H_j is preferred (chi-square, 2 degrees of freedom: 30
        is p = 3e-7 per window)
    isolation : D_j must exceed every other D_k by this much
    """

    threshold: float = 0.4
    confirm_s: float = 0.4
    min_force: float = 2.0
    velocity_noise: tuple[float, float] = (0.005, 0.002)
    residual_floor: float = 0.2
    window_s: float = 0.1
    memory_s: float = 2.0
    bias_memory_s: float = 20.0
    significance: float = 30.0
    isolation: float = 10.0

    def __post_init__(self) -> None:
        for name, lo, hi in (("threshold", 0.0, 1.0), ("confirm_s", 0.0, 60.0),
                             ("min_force", 0.0, 1e3), ("residual_floor", 1e-6, 1e3),
                             ("window_s", 0.0, 10.0), ("memory_s", 1e-3, 1e3),
                             ("bias_memory_s", 1e-3, 1e4),
                             ("significance", 0.0, 1e9), ("isolation", 0.0, 1e9)):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)
                                           and lo <= v <= hi):
                raise DetectorError(f"{_FIELD.get(name, name)}: must be in [{lo:g}, {hi:g}], "
                                    f"got {v!r}")
        vn = self.velocity_noise
        if (not isinstance(vn, tuple) or len(vn) != 2
                or not all(isinstance(x, (int, float)) and math.isfinite(x) and 0.0 <= x <= 10.0
                           for x in vn)):
            raise DetectorError(f"odometry_velocity_noise: expected (linear, angular) in "
                                f"[0, 10], got {vn!r}")


class FailureDetector:
    """The hypothesis tests and the failure decision.

    Parameters
    ----------
    vehicle : VehicleParams   the model (M, D, restoring, T, the thruster time constant)
    params : DetectorParams
    time_constant : the thrusters' lag [s] if not the vehicle file's (0: none)
    saturate : whether commands beyond the force bounds are clipped (the thrusters' own limit)

    Call :meth:`update` with each odometry (stamp, eta, nu) and :meth:`command` with each
    command sent to the thrusters; :meth:`update` returns the thrusters newly found failed.
    Failures are latched (a thruster found failed stays so until the detector is rebuilt).
    """

    def __init__(self, vehicle: VehicleParams, params: DetectorParams = DetectorParams(), *,
                 time_constant: float | None = None, saturate: bool = True) -> None:
        th = vehicle.thrusters
        self.params = params
        self.m = m = th.count
        self._M = vehicle.M
        self._D = vehicle.D
        self._T = th.T
        if saturate:
            self._lo, self._hi = th.f_min.copy(), th.f_max.copy()
        else:
            self._lo, self._hi = np.full(m, -np.inf), np.full(m, np.inf)
        self._tc = th.time_constant if time_constant is None else float(time_constant)
        self._g_coeffs = restoring_coefficients(vehicle.W, vehicle.B, vehicle.r_g, vehicle.r_b)
        M_diag = np.abs(np.diag(self._M))
        vl, va = params.velocity_noise
        self._nu_noise = np.array([vl, vl, vl, va, va, va])
        self._M_diag = M_diag
        self._prior = np.diag(1.0 / np.array(PRIOR_SIGMA) ** 2)
        # constant parts of the regressors: X_L = [I, T phi - g] and X_j = [T_j phi_j, T_j]
        self._XL = np.hstack([np.eye(6), np.zeros((6, 1))])
        self._X = np.stack([np.zeros((m, 6)), self._T.T], axis=2)
        self._w: dict[float, np.ndarray] = {}           # residual weights by window span
        # the step's arithmetic runs on Python floats (numpy's cost per call on 6- and
        # 8-vectors is most of a step): D's nonzeros row by row, the bounds as lists
        self._D_rows = [[(k, d) for k, d in enumerate(row) if d != 0.0]
                        for row in self._D.tolist()]
        self._lo_l, self._hi_l = self._lo.tolist(), self._hi.tolist()
        self.reset()

    def reset(self) -> None:
        """Forget everything (fits, failures)."""
        m = self.m
        self._f_hat = [0.0] * m                         # modelled actual forces [N]
        self._u = [0.0] * m                             # command being applied
        self.usable = np.ones(m)                        # health the command was made with
        self.failed: list[int] = []
        self._AL = np.zeros((7, 7))                     # long memory: sum X_L' W X_L, X_L = [I, T phi - g]
        self._yL = np.zeros(7)                          # ... X_L' W r
        self.bias = np.zeros(6)                         # b [N, N m]
        self.gain_error = 0.0                           # gamma
        self._suspect = False                           # one thruster stands out
        self._A = np.zeros((m, 2, 2))                   # per hypothesis: sum lambda^k X' W X
        self._y = np.zeros((m, 2))                      # ... X' W e
        self._rho = 0.0                                 # ... e' W e
        self._s2 = np.zeros(m)                          # ... phi_j^2
        self._weight = 0.0                              # ... 1
        self.statistic = np.zeros(m)                    # D_j of the last window
        self.misfit = np.zeros(m)                       # what H_j leaves, per degree of freedom
        self.relative_effectiveness = np.ones(m)        # under H_j, of the last window
        self._pending: tuple[int, float] | None = None  # (j, since) while confirming
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None
        self._window_start: tuple[float, np.ndarray] | None = None
        self._acc_lhs = [0.0] * 6
        self._acc_f = [0.0] * m
        self._acc_g = [0.0] * 6

    @property
    def f_hat(self) -> np.ndarray:
        """(m,) the modelled actual forces [N] (the commands through the lag)."""
        return np.array(self._f_hat)

    @property
    def u(self) -> np.ndarray:
        """(m,) the command being applied [N]."""
        return np.array(self._u)

    # ------------------------------------------------------------------ inputs
    def command(self, f: np.ndarray, health: np.ndarray | None = None) -> None:
        """The forces [N] just commanded (held until the next command), and the health factors
        the allocator used for them (a thruster known to have failed is not judged)."""
        self._u = np.asarray(f, dtype=float).tolist()
        if health is not None:
            self.usable = np.asarray(health, dtype=float).copy()

    def update(self, t: float, eta: np.ndarray, nu: np.ndarray) -> list[int]:
        """Take the odometry of time ``t`` [s]; returns the thrusters newly found failed."""
        phi, theta = np.asarray(eta, dtype=float)[3:5].tolist()
        nu = np.asarray(nu, dtype=float).tolist()
        g = restoring_terms(math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                            self._g_coeffs)
        last = self._last
        if last is not None and not t > last[0]:
            return []                                   # a repeat or an older stamp: ignore
        self._last = (t, nu, g)
        m = self.m
        if last is None or t - last[0] > MAX_GAP_S:
            # the first odometry, or after a gap (lost messages, a pause): start a new window
            self._window_start = (t, nu)
            self._acc_lhs = [0.0] * 6
            self._acc_f = [0.0] * m
            self._acc_g = [0.0] * 6
            return []
        dt = t - last[0]
        # the thruster lag f_dot = (sat(u) - f) / T over the step, exactly, and its mean force;
        # one pass over the thrusters, one over the DOFs (each numpy call on an 8-vector costs
        # as much as a thruster's whole arithmetic)
        f_hat, f_mean, acc_f = [], [], []
        if self._tc > 0.0:
            a = math.exp(-dt / self._tc)
            mean_gain, b = self._tc / dt, 1.0 - a
            for u, lo, hi, f, acc in zip(self._u, self._lo_l, self._hi_l, self._f_hat, self._acc_f):
                fs = min(max(u, lo), hi)
                fg = f - fs
                fm = fs + fg * mean_gain * b
                f_hat.append(fs + fg * a)
                f_mean.append(fm)
                acc_f.append(acc + dt * fm)
        else:
            for u, lo, hi, acc in zip(self._u, self._lo_l, self._hi_l, self._acc_f):
                fs = min(max(u, lo), hi)
                f_hat.append(fs)
                f_mean.append(fs)
                acc_f.append(acc + dt * fs)
        self._f_hat, self._acc_f = f_hat, acc_f
        # (4.9b) integrated over the step (trapezoid for D nu + g):
        # M (nu_1 - nu_0) = int (T f + b - D nu - g) dt
        nu_mid = [0.5 * (a + b) for a, b in zip(nu, last[1])]
        half_dt = dt * 0.5
        acc_lhs, acc_g = [], []
        for acc, acc_gi, row, gi, gl, tf in zip(self._acc_lhs, self._acc_g, self._D_rows, g,
                                               last[2], self._T.dot(np.array(f_mean)).tolist()):
            gs = gi + gl
            dnu = 0.0
            for k, d in row:
                dnu += d * nu_mid[k]
            acc_lhs.append(acc + dt * (dnu + 0.5 * gs - tf))
            acc_g.append(acc_gi + half_dt * gs)
        self._acc_lhs, self._acc_g = acc_lhs, acc_g
        t0, nu0 = self._window_start
        span = t - t0
        if span < self.params.window_s - 1e-9:
            return []
        dnu = np.array([a - b for a, b in zip(nu, nu0)])
        r = (self._M.dot(dnu) + self._acc_lhs) / span            # mean residual wrench
        phi = np.array(self._acc_f) / span                        # mean modelled forces
        g_mean = np.array(self._acc_g) / span
        self._acc_lhs = [0.0] * 6
        self._acc_f = [0.0] * m
        self._acc_g = [0.0] * 6
        self._window_start = (t, nu)
        self._test(r, phi, g_mean, span)
        return self._decide(t)

    # ------------------------------------------------------------------ the tests
    def _test(self, r: np.ndarray, phi: np.ndarray, g: np.ndarray, span: float) -> None:
        p = self.params
        lam = math.exp(-span / p.memory_s)
        # residual noise: velocity noise through M (nu_1 - nu_0) / span, and the model floor
        w = self._w.get(span)
        if w is None:
            w = 1.0 / ((math.sqrt(2.0) * self._M_diag * self._nu_noise / span) ** 2
                       + p.residual_floor ** 2)
            if len(self._w) < 64:                       # (spans are whole steps: a few values)
                self._w[span] = w
        T = self._T
        XL = self._XL.copy()
        XL[:, 6] = T.dot(phi) - g
        th0 = np.empty(7)
        th0[:6] = self.bias
        th0[6] = self.gain_error
        e = r - XL.dot(th0)                                # what H0 does not explain
        if not self._suspect:
            lam_b = math.exp(-span / p.bias_memory_s)
            XLw = XL * w[:, None]
            XLwT = XLw.T
            self._AL = lam_b * self._AL + XLwT.dot(XL)
            self._yL = lam_b * self._yL + XLwT.dot(r)
            thL = _solve(self._AL + LONG_PRIOR, self._yL)
            self.bias, self.gain_error = thL[:6], float(thL[6])
        # regressors (m, 6, 2) of H_j: [T_j phi_j, T_j]
        X = self._X.copy()
        X[:, :, 0] = (T * phi).T
        Xw = X * w[None, :, None]
        self._A = lam * self._A + _einsum("jki,jkl->jil", Xw, X)
        self._y = lam * self._y + _einsum("jki,k->ji", Xw, e)
        self._rho = lam * self._rho + float(e.dot(w * e))
        self._s2 = lam * self._s2 + phi ** 2
        self._weight = lam * self._weight + 1.0
        theta = _solve_stacked(self._A + self._prior, self._y[:, :, None])[:, :, 0]   # (m, 2)
        self.statistic = np.maximum(_einsum("ji,ji->j", self._y, theta), 0.0)
        # chi-square per degree of freedom of what H_j leaves (~1 if it explains the residual)
        self.misfit = np.maximum(self._rho - self.statistic, 0.0) / (6.0 * self._weight)
        # how it follows its command, relative to the others: 1 + alpha_j / (1 + gamma). (A push
        # c_j alone is no proof: a current along T_j changing looks the same.)
        self.relative_effectiveness = 1.0 + theta[:, 0] / max(1.0 + self.gain_error, 0.1)

    def _decide(self, t: float) -> list[int]:
        # (on Python floats: a handful of comparisons over m thrusters)
        p = self.params
        stat = self.statistic.tolist()
        weight = max(self._weight, 1e-12)
        failed = self.failed
        judged = [h > 0.0 and math.sqrt(s2 / weight) >= p.min_force and j not in failed
                  for j, (h, s2) in enumerate(zip(self.usable.tolist(), self._s2.tolist()))]
        if not any(judged):
            self._pending = None
            self._suspect = False
            return []
        j = max(range(self.m), key=lambda k: stat[k] if judged[k] else -math.inf)
        others = stat[:j] + stat[j + 1:]
        margin = stat[j] - (max(others) if others else 0.0)
        self._suspect = bool(stat[j] > p.significance and margin > p.isolation)
        ok = self._suspect and self.relative_effectiveness[j] < p.threshold
        if not ok:
            self._pending = None
            return []
        if self._pending is None or self._pending[0] != j:
            self._pending = (j, t)
        if t - self._pending[1] >= p.confirm_s - 1e-9:
            self._pending = None
            self.failed.append(j)
            return [j]
        return []

    # ------------------------------------------------------------------ results
    @property
    def effectiveness(self) -> np.ndarray:
        """(m,) each thruster's relative effectiveness under its failure hypothesis, in the
        last window (1 healthy, 0 dead or stuck); 0 for those found failed."""
        e = self.relative_effectiveness.copy()
        e[self.failed] = 0.0
        return e

    def health(self) -> np.ndarray:
        """(m,) the detector's report: 0 for the thrusters it found failed, 1 for the others."""
        h = np.ones(self.m)
        h[self.failed] = 0.0
        return h



def _solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``numpy.linalg.solve(A, b)`` for b (n,): the same LAPACK call (the same numbers) without
    the wrapper's checks and error state, a third of its time on 7 x 7. Only for A positive
    definite (here a sum of X' W X and a positive diagonal prior: never singular)."""
    return _umath_linalg.solve1(A, b, signature="dd->d")


def _solve_stacked(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``numpy.linalg.solve`` for stacked A (k, n, n), b (k, n, 1), as :func:`_solve`."""
    return _umath_linalg.solve(A, b, signature="dd->d")
