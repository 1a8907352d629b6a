"""Thruster-lag compensation: a lead filter (1 + T_lag s) / (1 + T_f s) on the commanded wrench.

The thesis's controller (6.22) assumes tau acts at once, but the thrusters follow their command
through a first-order lag (ch. 7: T = 0.4 s). The feedforward M alpha1_dot then arrives late,
which at the waypoints, where psi_d turns fastest, costs several degrees of heading error.
Cascading this lead with the lag leaves a lag of T_f only. The lead's high-frequency gain is
T_lag / T_f, so on a vehicle with noisy velocity estimates keep that ratio modest (or set
T_lag = 0 to switch it off).

Saturation. The lead inverts the lag of what the thrusters are asked for, so it must act on a
wrench they can deliver. Acting on the raw controller output, a transient far beyond the
thrusters (the feedforward of a heading reference that turns 100 deg in 0.1 s at a sharp
waypoint) is clipped on its way in, but the filter's state keeps it, and the lead's undershoot
afterwards (x + (T_lag/T_f - 1)(x - w) with w still large) is delivered in full, with the
opposite sign, and the vehicle spins the wrong way and makes extra full turns. Given ``attainable`` (the
allocator's achieved wrench for a wanted one), the lead acts on the attainable part only.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np


class LeadError(ValueError):
    """Bad lead-filter parameters or input."""


class LeadCompensator:
    """Discrete lead filter y = x + (T_lag - T_f) d, d = s / (1 + T_f s) x the filtered derivative.

    That is y = (1 + T_lag s) / (1 + T_f s) x.

    Parameters
    ----------
    T_lag : float   lag to cancel [s] (>= 0; 0 = pass-through)
    T_f : float     remaining lag, the derivative filter's time constant [s] (> 0)
    dt : float      sample period [s]
    n : int         signal width (6 for a body wrench)
    attainable : callable, optional
        Maps a wanted wrench (n,) to the nearest one the thrusters can deliver (n,); the lead
        acts on that (see the module docstring). None: on the input as it is.

    The derivative filter w_dot = (x - w) / T_f is discretised exactly for a zero-order-hold
    input. The first sample initialises w = x, so switching on produces no kick.
    """

    def __init__(self, T_lag: float, T_f: float, dt: float, n: int = 6,
                 attainable: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        for name, v, positive in (("T_lag", T_lag, False), ("T_f", T_f, True), ("dt", dt, True)):
            if not math.isfinite(v) or v < 0.0 or (positive and v == 0.0):
                raise LeadError(f"{name}: must be a finite number {'> 0' if positive else '>= 0'}, got {v!r}")
        self.T_lag = float(T_lag)
        self.T_f = float(T_f)
        self._a = 1.0 - math.exp(-dt / T_f)
        self._gain = (T_lag - T_f) / T_f
        self.n = n
        self.attainable = attainable
        self._w: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the filter state (the next sample re-initialises it)."""
        self._w = None

    def step(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample ``x`` (n,); returns the compensated signal (n,)."""
        if self.T_lag == 0.0:
            return x
        if self.attainable is not None:
            x = self.attainable(x)
        if self._w is None:
            self._w = np.array(x, dtype=float)
        d = x - self._w                        # T_f times the filtered derivative
        self._w = self._w + self._a * d
        return x + self._gain * d              # x + (T_lag - T_f) (x - w) / T_f
