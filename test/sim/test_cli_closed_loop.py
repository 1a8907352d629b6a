"""vortex-closed-loop: prints the metrics, writes figures and JSON; user mistakes exit 2 in one line."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from vortex_sim.cli import closed_loop_main

SHORT = """
name: short
description: two short segments
waypoints: [[0.0, 0.0], [2.0, 0.5], [4.0, 0.0]]
depth_m: 1.0
duration_s: 40.0
settle_s: 1.0
tuning:
  guidance: {u_max: 0.5, a_max: 0.3}
"""


@pytest.fixture()
def scenario(tmp_path):
    p = tmp_path / "short.yaml"
    p.write_text(SHORT)
    return p


def test_metrics_figure_and_json(scenario, tmp_path, capsys):
    out = tmp_path / "figs"
    js = tmp_path / "m.json"
    rc = closed_loop_main(["--scenario", str(scenario), "--out", str(out), "--json", str(js),
                           "--quiet", "--mu", "0.05"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "cross-track error, max" in text and "duration (path done)" in text
    png = out / "short.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
    doc = json.loads(js.read_text())
    assert doc[0]["scenario"] == "short"
    m = doc[0]["metrics"]
    assert m["duration_s"] > 0 and 0 <= m["cross_track_max_m"] < 0.2
    assert m["final_position_error_m"] < 0.05


def test_several_scenarios_one_column_each(scenario, capsys):
    assert closed_loop_main(["--scenario", str(scenario), "--scenario", str(scenario),
                             "--no-figure", "--quiet", "--no-lag"]) == 0
    header = capsys.readouterr().out.splitlines()[1]
    assert header.split()[-2:] == ["short", "short"]


@pytest.mark.parametrize("argv, message", [
    (["--scenario", "does_not_exist"], "no such file"),
    (["--alpha", "2"], "--alpha: must be <= 0.9"),
    (["--ki", "1,x,3"], "--ki"),
    (["--mu", "-1"], "--mu: must be >= 0"),
    (["--vehicle", "/nonexistent/vehicle.yaml"], "no such file"),
])
def test_user_mistakes_one_line_exit_2(argv, message, capsys):
    assert closed_loop_main(argv + ["--no-figure", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vortex-closed-loop: error:") and message in err[0]


def test_bad_scenario_field_named(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text(SHORT.replace("u_max: 0.5", "u_max: -0.5"))
    assert closed_loop_main(["--scenario", str(p), "--no-figure", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "u_max" in err and "Traceback" not in err


def test_console_script(scenario, tmp_path):
    exe = Path(sys.executable).parent / "vortex-closed-loop"
    ok = subprocess.run([str(exe), "--scenario", str(scenario), "--no-figure"], capture_output=True,
                        text=True, timeout=120)
    assert ok.returncode == 0 and "cross-track error, max" in ok.stdout
    assert "real time" in ok.stderr          # progress/speed report on stderr
    bad = subprocess.run([str(exe), "--scenario", str(tmp_path / "missing.yaml")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_robustness_study_columns(scenario, capsys):
    assert closed_loop_main(["--study", "robustness", "--scenario", str(scenario), "--no-figure",
                             "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Robustness against model error (sec. 7.2), short")
    header = out.splitlines()[1]
    for label in ("a=+0.0", "a=+0.5", "a=-0.5"):
        assert label in header
    assert header.count(" PD") == 3 and header.count(" Ki") == 2


def test_comparison_figure(scenario, tmp_path):
    from vortex_sim.closed_loop import run_closed_loop
    from vortex_sim.plots import comparison_figure, save
    from vortex_sim.scenario import load_scenario
    r = run_closed_loop(load_scenario(scenario))
    fig = comparison_figure([r, r], ["one", "two"], "title here")
    assert fig._suptitle.get_text() == "title here"
    p = save(fig, tmp_path / "sub" / "cmp.png")
    assert p.read_bytes()[:4] == b"\x89PNG"
