"""Angles (no ROS): the one wrap to [-pi, pi) every package uses (vortex-utils' ``ssa``)."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

_TWO_PI = 2.0 * math.pi


def wrap_to_pi(a: Any) -> Any:
    """``a`` wrapped to [-pi, pi) [rad]: a float for a float, an ndarray for an array-like."""
    if isinstance(a, (float, int)):
        return (a + math.pi) % _TWO_PI - math.pi
    return (np.asarray(a) + math.pi) % _TWO_PI - math.pi


def nearest_branch(a: float, ref: float) -> float:
    """The angle equal to ``a`` modulo 2 pi that is nearest ``ref`` (in [ref - pi, ref + pi))
    [rad]: how an unwrapped heading continues from a reference."""
    return ref + (a - ref + math.pi) % _TWO_PI - math.pi
