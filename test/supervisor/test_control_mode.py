"""The control-mode manager (vortex_supervisor/control_mode.py): the mode from the mission's
request and the risk (Fig. 5.4)."""
from __future__ import annotations

import pytest

from vortex_supervisor.control_mode import ControlModeManager


def test_starts_in_dp_follows_requests_and_risk_overrides_them():
    lines = []
    cm = ControlModeManager(log=lines.append)
    assert cm.mode == "DP"
    assert cm.update(request="MANEUVER") == "MANEUVER"
    assert cm.update(risk=True) == "RISK_DP"
    assert cm.update(request="DP") == "RISK_DP"          # the mission's wish waits
    assert cm.update(request="MANEUVER") == "RISK_DP"
    assert cm.update(risk=False) == "MANEUVER"           # then the latest wish
    assert cm.update(request="DP") == "DP"
    assert cm.update(request="DP") == "DP"               # no change, no event
    assert lines == ["control mode DP -> MANEUVER", "control mode MANEUVER -> RISK_DP",
                     "control mode RISK_DP -> MANEUVER", "control mode MANEUVER -> DP"]


def test_an_evasion_is_dp_even_during_a_risk():
    cm = ControlModeManager()
    assert cm.update(request="MANEUVER") == "MANEUVER"
    assert cm.update(risk=True) == "RISK_DP"
    assert cm.update(request="EVADE") == "DP"             # out of the obstacle's way
    assert cm.update(request="MANEUVER") == "RISK_DP"     # evasion over, the risk not yet
    assert cm.update(risk=False) == "MANEUVER"


def test_only_maneuver_dp_and_evade_can_be_requested():
    with pytest.raises(ValueError, match="RISK_DP"):
        ControlModeManager().update(request="RISK_DP")
