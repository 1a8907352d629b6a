"""The objective store (vortex_supervisor/objective.py): round trip and atomic writes."""
from __future__ import annotations

import json
import math
import os
import re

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


# ----------------------------------------------------------------------------- damaged stores
def _valid(p) -> str:
    store.save(Objective(mission="m", state="EnterGate_FollowPath", attempts={"EnterGate": 1},
                         setpoint=[1.0, 2.0, 0.5, 1.5]), p)
    return p.read_text()


def corrupt(p):
    text = _valid(p)
    p.write_bytes(text[:20].encode() + b"\xff\xfe\x00garbage" + text[40:].encode())


def truncated(p):
    p.write_text(_valid(p)[: len(_valid(p)) // 2])


def wrong_typed(p):
    data = json.loads(_valid(p))
    data["attempts"] = {"EnterGate": "once"}
    p.write_text(json.dumps(data))


def directory(p):
    p.mkdir()
    (p / "inside").write_text("x")


@pytest.mark.parametrize("damage, words", [(corrupt, "not text"), (truncated, "not valid JSON"),
                                           (wrong_typed, "attempts: expected dict[str, int]"),
                                           (directory, "Is a directory")],
                         ids=["corrupt", "truncated", "wrong_typed", "directory"])
def test_a_damaged_store_of_a_mission_in_progress_is_set_aside_and_ends_it(tmp_path, damage,
                                                                           words):
    p = tmp_path / "obj.json"
    damage(p)
    with pytest.raises(StoreError, match=re.escape(words)):
        store.load(p)
    got = store.open_store(str(p), resume_window_s=120.0)
    assert got.path == str(p) and got.persisted                # a new store can be written
    assert not p.exists() and got.set_aside.exists()          # kept for a post mortem
    assert got.set_aside.name.startswith("obj.json.unreadable-")
    assert words in got.problem and str(p) in got.problem
    assert words in got.abort_reason and str(p) in got.abort_reason
    assert got.set_aside.name in got.abort_reason


def test_a_damaged_store_of_an_old_mission_is_set_aside_without_ending_anything(tmp_path):
    p = tmp_path / "obj.json"
    truncated(p)
    os.utime(p, (0.0, 0.0))                                   # written long ago
    got = store.open_store(str(p), resume_window_s=120.0)
    assert got.abort_reason == "" and got.set_aside is not None and got.path == str(p)
    assert "unreadable" in got.problem


def test_good_stores_are_kept_when_young_and_removed_when_old(tmp_path):
    p = tmp_path / "obj.json"
    _valid(p)
    assert store.open_store(str(p), 120.0) == store.Opening(str(p))
    assert p.exists()
    os.utime(p, (0.0, 0.0))
    assert store.open_store(str(p), 120.0) == store.Opening(str(p)) and not p.exists()
    assert store.open_store("", 120.0) == store.Opening(None)


def test_an_unwritable_store_path_runs_unpersisted_and_says_why(tmp_path):
    (tmp_path / "file").write_text("a file where a folder should be")
    p = tmp_path / "file" / "obj.json"
    got = store.open_store(str(p), 120.0)
    assert got.path is None and not got.persisted and got.abort_reason == ""
    assert str(p) in got.problem and "not persisted" in got.problem
    assert "Not a directory" in got.problem


def test_a_young_store_in_a_folder_that_cannot_be_written_is_resumed_from_not_written(
        tmp_path, monkeypatch):
    p = tmp_path / "obj.json"
    _valid(p)

    def refused(*_a, **_k):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(store.tempfile, "mkstemp", refused)
    got = store.open_store(str(p), 120.0)
    assert got.path == str(p) and not got.persisted and got.abort_reason == ""
    assert "not writable (Permission denied)" in got.problem
