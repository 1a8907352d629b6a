"""The control modes (thesis sec. 5.2.2, Fig. 5.4) and the mission's mode requests (no ROS): the
strings of /supervisor/control_mode and /supervisor/mode_request, defined once.

Members are ``str``: they compare equal to the strings a message carries and go into one as
they are."""
from __future__ import annotations

from enum import StrEnum


class ControlMode(StrEnum):
    """The mode the guidance runs in (/supervisor/control_mode)."""

    MANEUVER = "MANEUVER"   #: path following (the maneuvering problem, sec. 6.2)
    DP = "DP"               #: station keeping at a setpoint
    RISK_DP = "RISK_DP"     #: a smooth stop on the path while a risk lasts


class ModeRequest(StrEnum):
    """What the mission manager asks the control-mode manager for (/supervisor/mode_request)."""

    MANEUVER = ControlMode.MANEUVER.value
    DP = ControlMode.DP.value
    #: DP to a setpoint out of an obstacle's way, granted during a risk too
    EVADE = "EVADE"
