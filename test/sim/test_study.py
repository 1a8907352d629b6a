"""vortex-study: a two-scenario sweep gives its table with --jobs 2 and on a local Dask cluster,
each run recorded and equal to the same run done alone; seeds make Monte-Carlo draws
reproducible; mistakes in a study file are one line naming the file and the field."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from vortex_sim.closed_loop import run_closed_loop
from vortex_sim.scenario import load_scenario
from vortex_sim.study import load_study, main
from conftest import REPO

SHORT = REPO / "test" / "scenarios" / "short.yaml"


@pytest.fixture()
def study(tmp_path):
    # two scenarios (the short path, and the same on other waypoints), a grid of two values each
    other = yaml.safe_load(SHORT.read_text())
    other.update(name="other", waypoints=[[0.0, 0.0], [3.0, -1.0], [6.0, 0.5]])
    (tmp_path / "other.yaml").write_text(yaml.safe_dump(other))
    doc = {"name": "two", "experiments": [
        {"name": "short", "scenario": str(SHORT), "grid": {"tuning.guidance.mu": [0.0, 0.5]}},
        {"name": "other", "scenario": str(tmp_path / "other.yaml"),
         "runs": [{"label": "nominal"}, {"label": "heavy", "model_error_alpha": 0.5}]}]}
    p = tmp_path / "two.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def check_table(out: Path):
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [(r["experiment"], r["label"]) for r in rows] == [
        ("short", "mu=0"), ("short", "mu=0.5"), ("other", "nominal"), ("other", "heavy")]
    md = (out / "results.md").read_text()
    assert md.count("\n| short |") == 2 and md.count("\n| other |") == 2
    for stem in ("short/mu_0", "short/mu_0.5", "other/nominal", "other/heavy"):
        for ext in (".json", ".npz", ".yaml"):
            assert (out / "runs" / f"{stem}{ext}").is_file(), stem + ext
    assert (out / "short_tracks.png").is_file() and (out / "other_tracks.png").is_file()
    # oracle: the same run done alone in this process, from its recorded scenario
    sc = load_scenario(out / "runs" / "other" / "heavy.yaml")
    assert sc.alpha == 0.5
    alone = run_closed_loop(sc).metrics
    got = {r["label"]: r for r in rows}["heavy"]
    assert float(got["cross_track_max_m"]) == pytest.approx(alone["cross_track_max_m"], rel=1e-12)
    assert float(got["duration_s"]) == pytest.approx(alone["duration_s"], rel=1e-12)
    mu = {r["label"]: float(r["along_track_rms_m"]) for r in rows if r["experiment"] == "short"}
    assert mu["mu=0.5"] != mu["mu=0"]
    return rows


def test_sweep_with_two_processes(study, tmp_path, capsys):
    assert main([str(study), "--out", str(tmp_path / "out"), "--jobs", "2", "--quiet"]) == 0
    check_table(tmp_path / "out")
    assert "4 runs in" in capsys.readouterr().out


def test_sweep_on_a_local_dask_cluster(study, tmp_path):
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        assert main([str(study), "--out", str(tmp_path / "dask"), "--scheduler",
                     cluster.scheduler_address, "--quiet"]) == 0
    rows = check_table(tmp_path / "dask")
    # the same numbers as the local processes (the runs are deterministic)
    assert main([str(study), "--out", str(tmp_path / "local"), "--jobs", "1", "--quiet"]) == 0
    local = list(csv.DictReader(open(tmp_path / "local" / "results.csv")))
    assert [r["cross_track_rms_m"] for r in rows] == [r["cross_track_rms_m"] for r in local]


def test_monte_carlo_draws_are_reproducible(tmp_path):
    doc = {"experiments": [{"name": "mc", "scenario": str(SHORT), "monte_carlo": {
        "runs": 4, "seed": 7, "waypoints": {"count": 4, "step_m": [2.0, 4.0], "turn_deg": [-60, 60]},
        "model_error_alpha": [-0.3, 0.3], "bias": [[-1, 1], 0, 0, 0, 0, 0],
        "thruster_time_constant_s": [0.2, 0.6], "success": {"cross_track_max_m": 0.5}}}]}
    p = tmp_path / "mc.yaml"
    p.write_text(yaml.safe_dump(doc))
    a, b = load_study(p)[2], load_study(p)[2]
    assert [s.scenario for s in a] == [s.scenario for s in b]       # same seed, same draws
    assert len({json.dumps(s.scenario["waypoints"]) for s in a}) == 4
    for s in a:
        assert -0.3 <= s.scenario["model_error_alpha"] <= 0.3
        assert 0.2 <= s.scenario["thruster_time_constant_s"] <= 0.6
        steps = np.linalg.norm(np.diff(np.array(s.scenario["waypoints"]), axis=0), axis=1)
        assert np.all((steps >= 2.0 - 1e-5) & (steps <= 4.0 + 1e-5))
    doc["experiments"][0]["monte_carlo"]["seed"] = 8
    p.write_text(yaml.safe_dump(doc))
    assert load_study(p)[2][0].scenario != a[0].scenario


@pytest.mark.parametrize("change, message", [
    ({"experiments": []}, "experiments: expected a non-empty list"),
    ({"experiments": [{"name": "x", "scenario": "path_a"}]}, "exactly one of runs, grid"),
    ({"experiments": [{"name": "x", "scenario": "nope", "runs": [{}]}]}, "no such file"),
    ({"experiments": [{"name": "x", "scenario": "path_a", "grid": {"tuning.guidance.mu": [-1.0]}}]},
     "mu: must be >= 0"),
    ({"experiments": [{"name": "x", "scenario": "path_a", "runs": [{"speed": 1.0}]}]},
     "unknown field 'speed'"),
    ({"experiments": [{"name": "x", "scenario": "path_a", "runs": [{}], "colour": 1}]},
     "unknown field 'colour'"),
    ({"experiments": [{"name": "x", "scenario": "path_a", "runs": [{"no_lag": "yes"}]}]},
     "no_lag: expected true or false"),
    ({"experiments": [{"name": "x", "scenario": "path_a", "monte_carlo": {"runs": 0}}]},
     "runs: expected an integer"),
])
def test_bad_study_one_line_exit_2(tmp_path, capsys, change, message):
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump({"name": "bad", **change}))
    assert main([str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vortex-study: error:") and message in err[0], err
    assert not (tmp_path / "o").exists()                 # nothing ran


def test_sil_refuses_in_process_only_options(study, tmp_path, capsys):
    doc = yaml.safe_load(study.read_text())
    doc["experiments"][1]["runs"][1]["no_saturation"] = True
    study.write_text(yaml.safe_dump(doc))
    assert main([str(study), "--sil", "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert "no_saturation: only in the in-process loop" in capsys.readouterr().err


@pytest.mark.parametrize("path", sorted((REPO / "config" / "studies").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_every_shipped_study_loads(path, shipped_study):
    # vortex-results runs these; a file the loader refuses (an alias once slipped in) would
    # only be found when the results are regenerated
    _name, _title, specs = shipped_study(path.name)
    assert specs and all(s.scenario.get("waypoints") or s.scenario.get("mission")
                         for s in specs)
    runs = [(s.experiment, s.label) for s in specs]
    assert len(set(runs)) == len(runs)


def test_a_tracks_figure_of_many_unlabelled_runs_draws_without_a_legend(tmp_path):
    """More than 12 runs of a mission (no waypoints): no run is labelled, and the figure has no
    legend to draw (matplotlib warned "No artists with labels" before)."""
    import warnings

    from vortex_sim.study import write_figures
    rows = [{"experiment": "courses", "label": f"{k} none heads",
             "params": {"course": k, "preset": "none", "coin_flip": "heads"},
             "track": [[0.0, 0.0], [float(k), 1.0]], "waypoints": None} for k in range(13)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        paths = write_figures(rows, tmp_path)
    assert [p.name for p in paths] == ["courses_tracks.png"] and paths[0].stat().st_size > 0
