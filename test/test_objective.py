"""The objective store (vortex_supervisor/objective.py): round trip and atomic writes."""
from __future__ import annotations

import math
import os

import pytest

from vortex_supervisor import objective as store
from vortex_supervisor.objective import Objective, StoreError


def test_round_trip(tmp_path):
    o = Objective(mission="m", state="EnterGate_FollowPath", attempts={"EnterGate": 1},
                  setpoint=[1.0, 2.0, 0.5, 1.5], targets=[[1.0, 2.0], [3.0, 4.0]],
                  segments=[[0, 0, 1, 2, 0.35, 0.4, 10.0, math.nan]], history=["Idle"])
    p = tmp_path / "obj.json"
    store.save(o, p)
    back = store.load(p)
    assert back.state == o.state and back.attempts == o.attempts and back.targets == o.targets
    assert math.isnan(back.segments[0][7]) and back.segments[0][:7] == o.segments[0][:7]
    assert store.load(tmp_path / "none.json") is None


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    p = tmp_path / "obj.json"
    store.save(Objective(mission="m", state="Idle"), p)

    def broken(*_a, **_k):
        raise OSError("disk full")
    monkeypatch.setattr(os, "fsync", broken)
    with pytest.raises(OSError, match="disk full"):
        store.save(Objective(mission="m", state="EnterGate_SetDepth"), p)
    assert store.load(p).state == "Idle"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["obj.json"]


@pytest.mark.parametrize("text, match", [("{", "not valid JSON"), ('{"version": 99}', "version"),
                                         ('{"version": 1, "colour": 1}', "unknown fields")])
def test_bad_stores_are_refused(tmp_path, text, match):
    p = tmp_path / "obj.json"
    p.write_text(text)
    with pytest.raises(StoreError, match=match):
        store.load(p)
