"""Tests of the ``vortex-path`` console script (vortex_guidance.cli)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vortex_guidance.cli import path_main

WAYPOINTS = "0,0 10,0 10,10 0,10"
EXE = Path(sys.executable).parent / "vortex-path"


def run(tmp_path, *extra, waypoints=WAYPOINTS, lam="2.0", samples="25"):
    out = tmp_path / "path.json"
    argv = ["--waypoints", waypoints, "--lambda", lam, "--samples", samples, "--json", str(out),
            *extra]
    return path_main(argv), out


def test_json_has_exactly_the_documented_layout_and_values(tmp_path, capsys):
    rc, out = run(tmp_path)
    assert rc == 0
    assert capsys.readouterr().err == ""
    doc = json.loads(out.read_text())
    assert set(doc) == {"lambda", "segments"}
    assert doc["lambda"] == 2.0
    wps = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], dtype=float)
    assert [seg["index"] for seg in doc["segments"]] == [0, 1, 2]
    for i, seg in enumerate(doc["segments"]):
        assert set(seg) == {"index", "start", "target", "samples"}
        assert seg["start"] == wps[i].tolist() and seg["target"] == wps[i + 1].tolist()
        smp = seg["samples"]
        assert set(smp) == {"theta", "p", "dp", "ddp", "dddp", "psi", "dpsi", "ddpsi"}
        assert_allclose(smp["theta"], np.linspace(0.0, 1.0, 25), rtol=0, atol=0)
        for key in ("p", "dp", "ddp", "dddp"):
            assert np.array(smp[key]).shape == (25, 2)
        for key in ("psi", "dpsi", "ddpsi"):
            assert np.array(smp[key]).shape == (25,)
        p, dp = np.array(smp["p"]), np.array(smp["dp"])
        # Oracles from the waypoints: the ends, the end tangent lambda * unit chord, and the
        # heading as the direction of the tangent.
        chord = wps[i + 1] - wps[i]
        assert_allclose(p[0], wps[i], atol=1e-12)
        assert_allclose(p[-1], wps[i + 1], atol=1e-12)
        assert_allclose(dp[-1], 2.0 * chord / np.linalg.norm(chord), atol=1e-12)
        assert_allclose(np.array(smp["ddp"])[[0, -1]], 0.0, atol=1e-12)
        wrapped = (np.array(smp["psi"]) - np.arctan2(dp[:, 1], dp[:, 0]) + math.pi) % (2 * math.pi)
        assert_allclose(wrapped - math.pi, 0.0, atol=1e-12)
        # Derivatives per unit theta: p' matches a difference of the sampled p.
        h = 1.0 / 24.0
        assert_allclose((p[2:] - p[:-2]) / (2 * h), dp[1:-1], rtol=0.05, atol=0.05 * 2.0)
    # The heading is continuous across the junctions: the last sample of a segment is the
    # first of the next.
    for a, b in zip(doc["segments"][:-1], doc["segments"][1:]):
        assert math.isclose(a["samples"]["psi"][-1], b["samples"]["psi"][0], abs_tol=1e-12)


def test_png_is_written(tmp_path):
    png = tmp_path / "path.png"
    rc, out = run(tmp_path, "--png", str(png), "--arrows", "3")
    assert rc == 0 and out.is_file()
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert width >= 400 and height >= 300


@pytest.mark.parametrize("kwargs, extra, words", [
    ({"lam": "abc"}, (), "--lambda"),
    ({"lam": "nan"}, (), "--lambda"),
    ({"lam": "0"}, (), "lambda"),
    ({"lam": "-1"}, (), "lambda"),
    ({"samples": "1"}, (), "--samples"),
    ({"samples": "ten"}, (), "--samples"),
    ({"waypoints": "0,0"}, (), "at least 2"),
    ({"waypoints": "0,0 1,x"}, (), "waypoint 1"),
    ({"waypoints": "0,0 1,2,3"}, (), "waypoint 1"),
    ({"waypoints": "0,0 5,5 5,5"}, (), "coincides"),
    ({"waypoints": "0,0 5,0 0,0"}, (), "vanishes"),
    ({}, ("--arrows", "-1"), "--arrows"),
    ({}, ("--bogus",), "unrecognized"),
])
def test_user_mistakes_give_one_error_line_and_exit_code_2(tmp_path, capsys, kwargs, extra, words):
    rc, out = run(tmp_path, *extra, **kwargs)
    assert rc == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("vortex-path: error: ") and words in lines[0]
    assert "Traceback" not in err
    assert not out.exists()


def test_missing_argument_and_unwritable_files(tmp_path, capsys):
    assert path_main(["--waypoints", WAYPOINTS, "--samples", "5", "--json", "x.json"]) == 2
    assert capsys.readouterr().err.strip() == (
        "vortex-path: error: the following arguments are required: --lambda")
    rc = path_main(["--waypoints", WAYPOINTS, "--lambda", "1", "--samples", "5",
                    "--json", str(tmp_path / "no" / "such" / "dir.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err == [err[0]]
    assert err[0].startswith("vortex-path: error: --json: cannot write")
    rc, _ = run(tmp_path, "--png", str(tmp_path / "no" / "dir.png"))
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and err == [err[0]]
    assert err[0].startswith("vortex-path: error: --png: cannot write")


def test_console_script_runs_as_a_subprocess(tmp_path):
    assert EXE.is_file(), f"{EXE} is not installed (pip install -e .)"
    out = tmp_path / "sub.json"
    ok = subprocess.run([str(EXE), "--waypoints", "0,0 5,5", "--lambda", "1.5", "--samples", "3",
                         "--json", str(out)], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
    doc = json.loads(out.read_text())
    assert doc["lambda"] == 1.5 and len(doc["segments"]) == 1
    assert doc["segments"][0]["samples"]["theta"] == [0.0, 0.5, 1.0]
    bad = subprocess.run([str(EXE), "--waypoints", "0,0 0,0", "--lambda", "1", "--samples", "3",
                          "--json", str(out)], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        "vortex-path: error: waypoint 1 (0, 0) coincides with the previous waypoint "
        "(within 1e-09 m)"]
