"""One control period of the vehicle, as the controller node and the in-process loop both run it:
backstepping on surge, sway and yaw (6.15-6.22), depth PID with its reference model (sec. 3.5.4),
roll and pitch level hold, and the lead compensation of the thruster lag -> the body wrench."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from .allocation import ThrustAllocator
from .backstepping import (BacksteppingController, BacksteppingGains, ControlOutput,
                           PathReference)
from .depth import DepthController, DepthParams, LevelParams, level_hold
from .lead import LeadCompensator
from .thruster_health import FaultTolerantAllocator
from .vehicle import VehicleParams


@dataclass(frozen=True)
class CycleOutput:
    """One control period's result.

    tau : (6,) commanded body wrench [X, Y, Z, K, M, N] [N, N m] (after the lead filter);
    control : the backstepping evaluation (z1, z2, alpha1, ...); zd : (z_d, z_d_dot, z_d_ddot)
    of the depth reference model [m, m/s, m/s^2].
    """

    tau: np.ndarray
    control: ControlOutput
    zd: tuple[float, float, float]


@dataclass(frozen=True)
class CycleTuning:
    """The live-tunable gains of a cycle (:meth:`ControlCycle.tuning`), checked and not yet
    swapped in."""

    gains: BacksteppingGains
    level: LevelParams
    depth: DepthParams


class ControlCycle:
    """The control law of every DOF, one call per control period.

    Parameters
    ----------
    controller : BacksteppingController   surge, sway, yaw (keeps the integral state xi)
    depth : DepthParams                   heave reference model and PID
    level : LevelParams                   roll and pitch PD
    lead : LeadCompensator                on the whole wrench
    dt : float                            control period [s]

    The depth controller starts at the first measured depth (its reference model at rest there).
    """

    def __init__(self, controller: BacksteppingController, depth: DepthParams, level: LevelParams,
                 lead: LeadCompensator, dt: float) -> None:
        self.controller = controller
        self.depth_params = depth
        self.level = level
        self.lead = lead
        self.dt = dt
        self.depth: DepthController | None = None

    @classmethod
    def for_vehicle(cls, M3: np.ndarray, D3: np.ndarray, M33: float, D33: float,
                    gains: BacksteppingGains, depth_omega: float, depth_zeta: float,
                    depth_Kp: float, depth_Ki: float, depth_Kd: float, level: LevelParams,
                    lag_compensation: float, lag_filter: float, dt: float,
                    allocator: ThrustAllocator | FaultTolerantAllocator | None = None
                    ) -> "ControlCycle":
        """The cycle from the vehicle's model (M3, D3 of the CDM (3.3), heave M33, D33) and the
        tuning (the controller node's parameters, config/tuning.yaml's controller section).
        With ``allocator`` the lead filter acts on the wrench the thrusters can deliver (the
        attainable one, :mod:`.lead`); None: on the whole wish (thrusters without bounds)."""
        depth = DepthParams(omega_ref=depth_omega, zeta_ref=depth_zeta, Kp=depth_Kp,
                            Ki=depth_Ki, Kd=depth_Kd, M33=float(M33), D33=float(D33))
        attainable = allocator.attainable if allocator is not None else None
        return cls(BacksteppingController(M3, D3, gains), depth, level,
                   LeadCompensator(lag_compensation, lag_filter, dt, attainable=attainable), dt)

    @classmethod
    def from_params(cls, p: Mapping[str, Any], vehicle: VehicleParams,
                    allocator: ThrustAllocator | FaultTolerantAllocator | None = None
                    ) -> "ControlCycle":
        """The cycle of the controller node's parameters ``p`` (its parameter table,
        ``CONTROLLER_PARAMS``; config/tuning.yaml's controller section): the one place the
        node, the closed loop and the mission loop build it. ``allocator`` as in
        :meth:`for_vehicle`."""
        gains, level = cycle_gains(p)
        return cls.for_vehicle(vehicle.M3, vehicle.D3, vehicle.M[2, 2], vehicle.D[2, 2], gains,
                               p["depth_omega_ref"], p["depth_zeta_ref"], p["depth_Kp"],
                               p["depth_Ki"], p["depth_Kd"], level, p["lag_compensation_s"],
                               p["lag_filter_s"], p["control_period_s"], allocator=allocator)

    def tuning(self, p: Mapping[str, Any]) -> CycleTuning:
        """The gains of ``p`` (the backstepping gains, the level hold, the depth PID), built and
        so checked by their constructors, for :meth:`retune`; the cycle is left as it is."""
        gains, level = cycle_gains(p)
        depth = replace(self.depth_params, Kp=p["depth_Kp"], Ki=p["depth_Ki"], Kd=p["depth_Kd"])
        return CycleTuning(gains, level, depth)

    def retune(self, tuning: CycleTuning) -> None:
        """Swap in the gains of ``tuning`` (:meth:`tuning`); the states (xi, the depth reference
        model and its integral, the lead filter) carry on."""
        gains, level, depth = tuning.gains, tuning.level, tuning.depth
        self.controller.gains = gains
        self.level = level
        self.depth_params = depth
        if self.depth is not None:
            self.depth.params = depth

    def step(self, eta: np.ndarray, nu: np.ndarray, ref: PathReference,
             z_cmd: float) -> CycleOutput:
        """The wrench for pose ``eta`` (6,) [x y z phi theta psi] and velocity ``nu`` (6,)
        [u v w p q r], the maneuvering reference ``ref`` and the commanded depth ``z_cmd`` [m].
        Advances the depth reference model and the lead filter by one period (not xi: see
        :meth:`integrate`)."""
        x, y, z, phi, theta, psi = eta.tolist()
        u, v, w, p, q, r = nu.tolist()
        if self.depth is None:
            self.depth = DepthController(self.depth_params, self.dt, z0=z)
        out = self.controller.compute(np.array((x, y, psi)), np.array((u, v, r)), ref)
        # NED vertical speed, third row of R(Theta) nu (4.4)
        z_dot = -math.sin(theta) * u + math.cos(theta) * (math.sin(phi) * v + math.cos(phi) * w)
        tau_z, zd = self.depth.step(z_cmd, z, z_dot)
        tau_k, tau_m = level_hold(phi, theta, p, q, self.level)
        tau_x, tau_y, tau_n = out.tau.tolist()
        tau = self.lead.step(np.array([tau_x, tau_y, tau_z, tau_k, tau_m, tau_n]))
        return CycleOutput(tau=tau, control=out, zd=zd)

    def integrate(self, out: CycleOutput, dt: float) -> None:
        """xi over ``dt`` [s] with the z2 of ``out`` (6.21)."""
        self.controller.integrate(out.control, dt)

    @property
    def xi(self) -> np.ndarray:
        """(3,) integral state of (6.21)."""
        return self.controller.xi


def cycle_gains(p: Mapping[str, Any]) -> tuple[BacksteppingGains, LevelParams]:
    """The backstepping gains and the level hold of the controller's parameters ``p``."""
    gains = BacksteppingGains.from_values(K1=p["K1"], K2=p["K2"], kappa=p["kappa"], Ki=p["Ki"],
                                          xi_max=p["xi_max"])
    level = LevelParams(Kp_roll=p["roll_Kp"], Kd_roll=p["roll_Kd"], Kp_pitch=p["pitch_Kp"],
                        Kd_pitch=p["pitch_Kd"])
    return gains, level
