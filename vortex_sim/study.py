"""vortex-study: sweeps of scenarios and overrides, run in parallel, tabled and drawn.

A study file (``config/studies/*.yaml``) names experiments; each takes a scenario and a list of
runs, a grid of overrides (every combination), or a Monte-Carlo draw (random paths, model error,
bias, thruster lag, from a seed). An override is a mapping of scenario fields, dotted paths
into them (``tuning.guidance.mu``) or the run options ``no_lag`` / ``no_saturation``; every
resulting scenario is checked like a scenario file. Runs go through a ``concurrent.futures``
executor: local processes (``--jobs``) or a Dask cluster (``--scheduler``, through
``Client.get_executor()``), so a large study runs on a cluster unchanged. The in-process loop
is the default; ``--sil`` runs the same grid through vortex-sil (each run picks and locks its
own ROS domain). Every run is recorded (its scenario, metrics and time series; the bag with
``--sil``), then one table (CSV and markdown) and comparison figures are written.
"""
from __future__ import annotations

import copy
import csv
import itertools
import json
import math
import os
import subprocess
import sys
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from vortex_common.cliutil import ArgumentParser, run_cli
from vortex_common.config import ConfigError, config_path, load_yaml

PROG = "vortex-study"
STUDY_FIELDS = ("name", "description", "defaults", "experiments")
EXPERIMENT_FIELDS = ("name", "description", "section", "scenario", "runs", "grid", "monte_carlo",
                     "courses", "defaults")
OPTIONS = ("no_lag", "no_saturation")
MC_FIELDS = ("runs", "seed", "waypoints", "model_error_alpha", "bias", "thruster_time_constant_s",
             "success")
#: Columns of the table besides the varied parameters.
TABLE_METRICS = ("cross_track_max_m", "cross_track_rms_m", "distance_to_path_max_m",
                 "along_track_max_m", "along_track_mean_m", "heading_error_max_deg",
                 "heading_error_rms_deg", "speed_error_rms_mps", "yaw_acceleration_rms_deg_s2",
                 "thrust_energy_J", "duration_s", "saturated_fraction")


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: plain data, so that it pickles to any worker.

    experiment, label : names (label unique within the experiment); params : the varied values
    shown in the table; scenario : the merged scenario mapping; source : where it came from
    (for error messages); options : no_lag / no_saturation; success : Monte-Carlo criteria.
    """

    experiment: str
    label: str
    params: dict[str, Any]
    scenario: dict[str, Any]
    source: str
    options: dict[str, bool] = field(default_factory=dict)
    success: dict[str, float] = field(default_factory=dict)

    @property
    def stem(self) -> str:
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in self.label)
        return f"{self.experiment}/{safe}"


# ----------------------------------------------------------------------------- the study file
def _set_dotted(doc: dict[str, Any], key: str, value: Any, where: str) -> None:
    parts = key.split(".")
    d = doc
    for p in parts[:-1]:
        nxt = d.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{where}: {key}: '{p}' is not a mapping")
        d = nxt
    d[parts[-1]] = copy.deepcopy(value)


def _merge(doc: dict[str, Any], over: Mapping[str, Any], where: str) -> tuple[dict[str, Any], dict[str, bool]]:
    """``doc`` with the override ``over`` applied (nested mappings merged, dotted keys set);
    returns it and the run options the override holds."""
    out = copy.deepcopy(doc)
    options: dict[str, bool] = {}

    def apply(d: dict[str, Any], o: Mapping[str, Any]) -> None:
        for k, v in o.items():
            if isinstance(v, Mapping) and isinstance(d.get(k), dict):
                apply(d[k], v)
            else:
                d[k] = copy.deepcopy(v)

    for key, value in over.items():
        if key in OPTIONS:
            if not isinstance(value, bool):
                raise ConfigError(f"{where}: {key}: expected true or false, got {value!r}")
            options[key] = value
        elif key == "label":
            continue
        elif "." in key:
            _set_dotted(out, key, value, where)
        elif isinstance(value, Mapping) and isinstance(out.get(key), dict):
            apply(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out, options


def _label(params: Mapping[str, Any]) -> str:
    def short(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:g}"
        if isinstance(v, (list, tuple)):
            return ",".join(short(x) for x in v)
        return str(v)
    return " ".join(f"{k.split('.')[-1]}={short(v)}" for k, v in params.items()) or "base"


def _check_keys(d: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    for k in d:
        if k not in allowed:
            raise ConfigError(f"{where}: unknown field '{k}' (allowed: {', '.join(allowed)})")


def _scenario_doc(name: Any, where: str) -> tuple[dict[str, Any], str]:
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where}: scenario: expected a scenario name or file")
    p = name if os.path.exists(name) or name.endswith((".yaml", ".yml")) else \
        os.path.join("scenarios", name + ".yaml")
    path = config_path(p)
    doc = load_yaml(path)
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a mapping")
    return doc, str(path)


def _uniform(rng: np.random.Generator, spec: Any, where: str) -> float:
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        return float(spec)
    if (isinstance(spec, list) and len(spec) == 2 and all(isinstance(v, (int, float)) for v in spec)
            and spec[0] <= spec[1]):
        return float(rng.uniform(spec[0], spec[1]))
    raise ConfigError(f"{where}: expected a number or a range [low, high], got {spec!r}")


def _monte_carlo(mc: Mapping[str, Any], base: dict[str, Any], where: str) -> list[tuple[dict, dict, dict]]:
    """(params, override, success) of each Monte-Carlo run, drawn from ``mc['seed']``."""
    _check_keys(mc, MC_FIELDS, where)
    n = mc.get("runs")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100000:
        raise ConfigError(f"{where}.runs: expected an integer in 1..100000, got {n!r}")
    seed = mc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{where}.seed: expected an integer >= 0, got {seed!r}")
    success = mc.get("success", {})
    if not isinstance(success, Mapping):
        raise ConfigError(f"{where}.success: expected a mapping of metric: largest value")
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        over: dict[str, Any] = {}
        params: dict[str, Any] = {"run": k}
        wps = mc.get("waypoints")
        if wps is not None:
            if not isinstance(wps, Mapping):
                raise ConfigError(f"{where}.waypoints: expected count, step_m, turn_deg")
            _check_keys(wps, ("count", "step_m", "turn_deg"), f"{where}.waypoints")
            count = wps.get("count", 5)
            if isinstance(count, bool) or not isinstance(count, int) or not 2 <= count <= 1000:
                raise ConfigError(f"{where}.waypoints.count: expected an integer in 2..1000")
            heading, p, pts = float(rng.uniform(-math.pi, math.pi)), np.zeros(2), [[0.0, 0.0]]
            for _ in range(count - 1):
                step = _uniform(rng, wps.get("step_m", [3.0, 6.0]), f"{where}.waypoints.step_m")
                if pts[1:]:
                    heading += math.radians(_uniform(rng, wps.get("turn_deg", [-90.0, 90.0]),
                                                     f"{where}.waypoints.turn_deg"))
                p = p + step * np.array([math.cos(heading), math.sin(heading)])
                pts.append([round(float(p[0]), 6), round(float(p[1]), 6)])
            over["waypoints"] = pts
            over["start"] = {"position_m": [0.0, 0.0, float(base.get("depth_m", 1.0))]}
        for key in ("model_error_alpha", "thruster_time_constant_s"):
            if key in mc:
                over[key] = round(_uniform(rng, mc[key], f"{where}.{key}"), 6)
                params[key] = over[key]
        if "bias" in mc:
            b = mc["bias"]
            if not isinstance(b, list) or len(b) != 6:
                raise ConfigError(f"{where}.bias: expected 6 numbers or ranges [low, high]")
            over["bias"] = [round(_uniform(rng, v, f"{where}.bias"), 6) for v in b]
            params["bias"] = over["bias"]
        out.append((params, over, dict(success)))
    return out


def load_study(path: str | os.PathLike[str]) -> tuple[str, str, list[RunSpec]]:
    """Read and check a study file; returns (name, description, runs). Every run's scenario is
    checked now, so a mistake stops the study before anything runs."""
    from .scenario import scenario_from_dict
    p = Path(path)
    if not p.exists() and not str(path).endswith((".yaml", ".yml")):
        p = Path(config_path(os.path.join("studies", f"{path}.yaml")))
    src = str(p)
    doc = load_yaml(p)
    if not isinstance(doc, dict):
        raise ConfigError(f"{src}: expected a mapping with experiments")
    _check_keys(doc, STUDY_FIELDS, src)
    name = str(doc.get("name", p.stem))
    defaults = doc.get("defaults") or {}
    exps = doc.get("experiments")
    if not isinstance(exps, list) or not exps:
        raise ConfigError(f"{src}: experiments: expected a non-empty list")
    specs: list[RunSpec] = []
    seen_exp = set()
    for j, e in enumerate(exps):
        where = f"{src}: experiments[{j}]"
        if not isinstance(e, Mapping):
            raise ConfigError(f"{where}: expected a mapping")
        _check_keys(e, EXPERIMENT_FIELDS, where)
        ename = e.get("name")
        if not isinstance(ename, str) or not ename or ename in seen_exp:
            raise ConfigError(f"{where}.name: expected a unique name, got {ename!r}")
        seen_exp.add(ename)
        where = f"{src}: {ename}"
        base, base_src = _scenario_doc(e.get("scenario"), where)
        base, base_opts = _merge(base, defaults, f"{src}: defaults")
        base, exp_opts = _merge(base, e.get("defaults") or {}, f"{where}.defaults")
        kinds = [k for k in ("runs", "grid", "monte_carlo", "courses") if k in e]
        if len(kinds) != 1:
            raise ConfigError(f"{where}: give exactly one of runs, grid, monte_carlo, courses")
        items: list[tuple[dict, dict, dict]] = []
        if "runs" in e:
            runs = e["runs"]
            if not isinstance(runs, list) or not runs or not all(isinstance(r, Mapping) for r in runs):
                raise ConfigError(f"{where}.runs: expected a list of overrides")
            for r in runs:
                params = {k: v for k, v in r.items() if k != "label"}
                items.append((params, dict(r), {}))
        elif "grid" in e:
            grid = e["grid"]
            if not isinstance(grid, Mapping) or not grid or not all(
                    isinstance(v, list) and v for v in grid.values()):
                raise ConfigError(f"{where}.grid: expected a mapping of key: [values ...]")
            keys = list(grid)
            for combo in itertools.product(*(grid[k] for k in keys)):
                params = dict(zip(keys, combo))
                items.append((params, dict(params), {}))
        elif "courses" in e:
            from .mission_study import course_runs
            if base.get("mission") is None:
                raise ConfigError(f"{where}.courses: needs a mission scenario")
            items = course_runs(e["courses"], f"{where}.courses")
        else:
            if not isinstance(e["monte_carlo"], Mapping):
                raise ConfigError(f"{where}.monte_carlo: expected a mapping")
            items = _monte_carlo(e["monte_carlo"], base, f"{where}.monte_carlo")
        labels = set()
        for params, over, success in items:
            label = str(over.get("label")) if "label" in over else _label(params)
            if label in labels:
                raise ConfigError(f"{where}: two runs labelled '{label}'")
            labels.add(label)
            rwhere = f"{where} [{label}]"
            doc_r, opts = _merge(base, over, rwhere)
            doc_r["name"] = f"{ename}: {label}"
            scenario_from_dict(doc_r, rwhere)                  # checked now, raises ConfigError
            specs.append(RunSpec(experiment=ename, label=label, params=params, scenario=doc_r,
                                 source=rwhere, options={**base_opts, **exp_opts, **opts},
                                 success=success))
    return name, str(doc.get("description", "")), specs


# ----------------------------------------------------------------------------- one run
def execute_run(spec: RunSpec, out: str, sil: bool = False) -> dict[str, Any]:
    """Run ``spec`` (in-process, or through vortex-sil) and record it under ``out``; returns
    the row of the table: labels, params, metrics and a thinned track for the figures."""
    from .scenario import scenario_from_dict
    base = Path(out) / "runs" / spec.stem
    base.parent.mkdir(parents=True, exist_ok=True)
    rec = lambda ext: base.parent / f"{base.name}{ext}"  # noqa: E731 - labels hold dots
    scen_file = rec(".yaml")
    scen_file.write_text(yaml.safe_dump(spec.scenario, sort_keys=False))
    mission = None
    if spec.scenario.get("mission") is not None:
        if sil:
            raise ConfigError(f"{spec.source}: --sil: a mission run goes through vortex-sil on "
                              f"its scenario file ({scen_file})")
        metrics, track, mission = _run_mission(spec, rec)
    elif sil:
        metrics, track = _run_sil(spec, scen_file, rec(".mcap"))
    else:
        from .closed_loop import run_closed_loop
        sc = scenario_from_dict(spec.scenario, spec.source)
        r = run_closed_loop(sc, thruster_lag=not spec.options.get("no_lag", False),
                            saturate=not spec.options.get("no_saturation", False))
        metrics = r.metrics
        np.savez_compressed(rec(".npz"), t=r.t, eta=r.eta, nu=r.nu, eta_d=r.eta_d,
                            s=r.s, u_d=r.u_d, along=r.along, cross=r.cross,
                            heading_error=r.heading_error, f_cmd=r.f_cmd, tau=r.tau)
        track = r.eta[:, :2]
    clean = {k: (float(v) if math.isfinite(v) else None) for k, v in metrics.items()}
    ok = _success(clean, spec.success) if spec.success else None
    if mission is not None:
        ok = mission["success"]
    row = {"experiment": spec.experiment, "label": spec.label, "params": spec.params,
           "metrics": clean, "success": ok, "options": spec.options,
           "waypoints": spec.scenario.get("waypoints"),
           "track": track[:: max(1, len(track) // 400)].tolist()}
    if mission is not None:
        row["mission"] = mission
    rec(".json").write_text(json.dumps(row, indent=1) + "\n")
    return row


def _run_mission(spec: RunSpec, rec) -> tuple[dict[str, float | None], np.ndarray, dict]:
    """A mission run in the in-process mission loop: its numbers, track and mission row
    (:func:`vortex_sim.mission_study.mission_metrics`); the time series go to the .npz."""
    import time

    from .mission_loop import run_mission_loop
    from .mission_study import error_metrics, mission_metrics, numeric
    from .scenario import scenario_from_dict
    sc = scenario_from_dict(spec.scenario, spec.source)
    t0 = time.perf_counter()
    try:
        r = run_mission_loop(sc)
    except ConfigError:
        raise                                   # the scenario's fault: the study stops
    except Exception as exc:                    # noqa: BLE001 - the run's: recorded, not fatal
        m = error_metrics(sc, exc, time.perf_counter() - t0)
        nums = {k: (math.nan if v is None else float(v)) for k, v in numeric(m).items()}
        return nums, np.zeros((0, 2)), m
    m = mission_metrics(sc, r, time.perf_counter() - t0)
    np.savez_compressed(rec(".npz"), t=r.t, eta=r.eta, nu=r.nu, u_d=r.u_d, z_d=r.z_d)
    nums = {k: (math.nan if v is None else float(v)) for k, v in numeric(m).items()}
    return nums, r.eta[:, :2], m


def _success(metrics: Mapping[str, float | None], criteria: Mapping[str, float]) -> bool:
    """A Monte-Carlo run succeeds if it finished its path and every criterion holds."""
    if metrics.get("duration_s") is None:
        return False
    return all(metrics.get(k) is not None and metrics[k] <= float(v) for k, v in criteria.items())


def _run_sil(spec: RunSpec, scen_file: Path, bag: Path) -> tuple[dict[str, float], np.ndarray]:
    from .bag_metrics import bag_metrics, read_run
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}  # vortex-sil locks one
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    exe = Path(sys.executable).parent / "vortex-sil"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "vortex_sim.sil"]
    p = subprocess.run(cmd + ["--scenario", str(scen_file), "--record", str(bag)],
                       capture_output=True, text=True, env=env, timeout=3600)
    if p.returncode != 0:
        tail = (p.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise RuntimeError(f"{spec.source}: vortex-sil exited with {p.returncode}: {tail}")
    run = read_run(bag)
    return bag_metrics(run), run.eta[:, :2]


# ----------------------------------------------------------------------------- the sweep
def make_executor(jobs: int, scheduler: str | None) -> tuple[Executor, Any]:
    """A local process pool, or the concurrent.futures executor of a Dask cluster."""
    if scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("--scheduler: needs the 'distributed' package") from None
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        return client.get_executor(), client
    return ProcessPoolExecutor(max_workers=jobs), None


def run_study(specs: Sequence[RunSpec], out: Path, *, jobs: int = 1, scheduler: str | None = None,
              sil: bool = False, progress: bool = True) -> list[dict[str, Any]]:
    """Run every spec through the executor, recording each; returns the rows in spec order."""
    out.mkdir(parents=True, exist_ok=True)
    executor, client = make_executor(jobs, scheduler)
    rows: dict[int, dict[str, Any]] = {}
    try:
        futures = {executor.submit(execute_run, s, str(out), sil): k for k, s in enumerate(specs)}
        from tqdm import tqdm
        with tqdm(total=len(futures), desc=PROG, unit="run", disable=not progress,
                  file=sys.stderr) as bar:
            for fut in as_completed(futures):
                rows[futures[fut]] = fut.result()
                bar.update(1)
    finally:
        executor.shutdown(wait=True)
        if client is not None:
            client.close()
    return [rows[k] for k in range(len(specs))]


# ----------------------------------------------------------------------------- table, figures
def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def write_table(rows: Sequence[Mapping[str, Any]], out: Path,
                study: str | None = None) -> tuple[Path, Path]:
    """results.csv (every metric) and results.md (the main ones), one row per run; a mission
    study's results.md names ``study`` (the study file's name; the folder's by default) in
    the commands that repeat a run."""
    keys = sorted({k for r in rows for k in r["metrics"]})
    params = list(dict.fromkeys(k for r in rows for k in r["params"]))
    csv_path, md_path = out / "results.csv", out / "results.md"
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["experiment", "label", *params, "success", *keys])
        for r in rows:
            w.writerow([r["experiment"], r["label"], *[_fmt(r["params"].get(p)) for p in params],
                        "" if r["success"] is None else r["success"],
                        *["" if r["metrics"].get(k) is None else r["metrics"][k] for k in keys]])
    if any("mission" in r for r in rows):
        from .mission_study import document_section
        md_path.write_text(document_section([r for r in rows if "mission" in r],
                                            study or out.name, str(out)))
    else:
        md_path.write_text(markdown_table(rows) + "\n")
    return csv_path, md_path


#: Markdown columns: metric key, header.
MD_COLUMNS = (("cross_track_max_m", "cross-track max [m]"), ("distance_to_path_max_m",
              "dist. to path max [m]"), ("along_track_mean_m", "along-track mean [m]"),
              ("heading_error_max_deg", "heading max [deg]"), ("heading_error_rms_deg",
              "heading RMS [deg]"), ("speed_error_rms_mps", "speed err. RMS [m/s]"),
              ("yaw_acceleration_rms_deg_s2", "yaw acc. RMS [deg/s²]"), ("thrust_energy_J",
              "energy [J]"), ("duration_s", "duration [s]"))


def markdown_table(rows: Sequence[Mapping[str, Any]], experiment: bool = True) -> str:
    head = (["experiment"] if experiment else []) + ["run"] + [h for _, h in MD_COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        m = r["metrics"]
        cells = ([r["experiment"]] if experiment else []) + [r["label"]]
        for key, _ in MD_COLUMNS:
            v = m.get(key)
            cells.append("not done" if v is None and key == "duration_s" else
                         "-" if v is None else f"{v:+.3f}" if key == "along_track_mean_m" else
                         f"{v:.0f}" if key == "thrust_energy_J" else f"{v:.3f}" if key.endswith("_m")
                         else f"{v:.2f}" if not key.endswith("mps") else f"{v:.3f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def monte_carlo_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success rate and percentiles (50, 90, 99, max) of the main metrics of Monte-Carlo rows."""
    ok = [r["success"] for r in rows if r["success"] is not None]
    out: dict[str, Any] = {"runs": len(rows), "success_rate": float(np.mean(ok)) if ok else None}
    for key in ("cross_track_max_m", "heading_error_max_deg", "duration_s"):
        v = np.array([r["metrics"][key] for r in rows if r["metrics"].get(key) is not None])
        out[key] = ({p: float(np.percentile(v, p)) for p in (50, 90, 99)} | {"max": float(v.max())}
                    if v.size else None)
    return out


def write_figures(rows: Sequence[Mapping[str, Any]], out: Path) -> list[Path]:
    """Per experiment: the overlaid tracks and, for a one-parameter sweep of numbers, the main
    metrics against that parameter."""
    from matplotlib.figure import Figure

    from .plots import save
    written = []
    for exp in dict.fromkeys(r["experiment"] for r in rows):
        rs = [r for r in rows if r["experiment"] == exp]
        fig = Figure(figsize=(8, 6.5), constrained_layout=True)
        a = fig.subplots()
        for r in rs[:40]:
            tr = np.array(r["track"], dtype=float).reshape(-1, 2)   # (a run that raised: none)
            a.plot(tr[:, 1], tr[:, 0], lw=1, label=r["label"] if len(rs) <= 12 else None)
        for r in rs[:1]:
            if r.get("waypoints") is None:
                continue                    # a mission: its course is the world's
            wp = np.array(r["waypoints"], dtype=float)
            a.plot(wp[:, 1], wp[:, 0], "ko", ms=4, label="waypoints")
        a.set_xlabel("East [m]")
        a.set_ylabel("North [m]")
        a.set_aspect("equal", adjustable="datalim")
        a.set_title(f"{exp}: tracks" + (f" (first 40 of {len(rs)})" if len(rs) > 40 else ""))
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:    # (more than 12 runs of a mission: no labels)
            a.legend(fontsize=7)
        written.append(save(fig, out / f"{exp}_tracks.png"))
        keys = list(dict.fromkeys(k for r in rs for k in r["params"]))
        if len(keys) == 1 and len(rs) > 2 and all(
                isinstance(r["params"].get(keys[0]), (int, float)) for r in rs) and keys[0] != "run":
            x = np.array([float(r["params"][keys[0]]) for r in rs])
            fig = Figure(figsize=(11, 3.6), constrained_layout=True)
            ax = fig.subplots(1, 3)
            for a, (key, label) in zip(ax, (("cross_track_max_m", "cross-track max [m]"),
                                            ("heading_error_max_deg", "heading error max [deg]"),
                                            ("duration_s", "duration [s]"))):
                y = np.array([np.nan if r["metrics"][key] is None else r["metrics"][key] for r in rs])
                a.plot(x, y, "o-")
                a.set_xlabel(keys[0].split(".")[-1])
                a.set_ylabel(label)
                a.grid(alpha=0.3)
            fig.suptitle(f"{exp}: metrics against {keys[0]}")
            written.append(save(fig, out / f"{exp}_{keys[0].split('.')[-1]}.png"))
    return written


# ----------------------------------------------------------------------------- the command
def main_args(argv: Sequence[str] | None) -> int:
    ap = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    ap.add_argument("study", help="study file, or a name in config/studies/ (chapter7, beyond)")
    ap.add_argument("--out", help="folder for the runs, the table and the figures "
                    "(default: out/study/<name>)")
    ap.add_argument("--sil", action="store_true", help="run every run through vortex-sil (the "
                    "ROS graph, recorded) instead of the in-process loop")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                    help="parallel local processes (default: the number of CPUs)")
    ap.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler "
                    "(tcp://host:8786) instead of local processes")
    ap.add_argument("--only", action="append", metavar="EXPERIMENT",
                    help="run only this experiment (repeat for several)")
    ap.add_argument("--run", action="append", metavar="LABEL",
                    help="run only the run of this label (repeat for several), e.g. "
                    "--run '17 harsh tails'; prints what it did and how to repeat it in SIL")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1, got {args.jobs}")
    name, _desc, specs = load_study(args.study)
    if args.run:
        labels = {s.label for s in specs}
        for lab in args.run:
            if lab not in labels:
                raise ConfigError(f"--run '{lab}': no run of that label in {name} (e.g. "
                                  f"'{specs[0].label}')")
        specs = [s for s in specs if s.label in args.run]
    if args.only:
        known = {s.experiment for s in specs}
        for o in args.only:
            if o not in known:
                raise ConfigError(f"--only {o}: no such experiment (have: {', '.join(sorted(known))})")
        specs = [s for s in specs if s.experiment in args.only]
    if args.sil:
        for s in specs:
            if any(s.options.values()):
                raise ConfigError(f"{s.source}: {', '.join(k for k, v in s.options.items() if v)}: "
                                  "only in the in-process loop (the graph's plant always has "
                                  "its lag and saturation)")
    out = Path(args.out or Path("out") / "study" / name)
    import time
    t0 = time.perf_counter()
    try:
        rows = run_study(specs, out, jobs=args.jobs, scheduler=args.scheduler, sil=args.sil,
                         progress=not args.quiet)
    except RuntimeError as exc:                    # a run failed (a SIL node died, ...)
        print(f"{PROG}: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    if args.run:                                   # a few runs: what each did, how to repeat
        _print_runs(rows, name, out)
        return 0
    # how long it took, for docs/results.md (vortex_sim.results --timing)
    (out / "timing.json").write_text(json.dumps(
        {"study": name, "runs": len(rows), "jobs": args.jobs, "scheduler": args.scheduler,
         "cpus": os.cpu_count(), "wall_s": round(wall, 1),
         "load_average": [round(x, 2) for x in os.getloadavg()]}) + "\n")
    csv_path, md_path = write_table(rows, out, name)
    figs = write_figures(rows, out)
    if any("mission" in r for r in rows):
        from .mission_study import summary
        for p in summary([r for r in rows if "mission" in r]):
            print(f"{p['preset']}: {p['success']} of {p['runs']} runs succeeded "
                  f"({100 * p['rate']:.0f} %), {p['collided']} with a collision")
    else:
        print(markdown_table(rows))
    for exp in dict.fromkeys(r["experiment"] for r in rows):
        rs = [r for r in rows if r["experiment"] == exp and r["success"] is not None]
        if rs:
            mc = monte_carlo_summary(rs)
            print(f"{exp}: success rate {mc['success_rate']:.0%} of {mc['runs']} runs")
    print(f"{PROG}: {len(rows)} runs in {out}/runs, table {csv_path} and {md_path}, "
          f"{len(figs)} figures")
    return 0


def _print_runs(rows: Sequence[Mapping[str, Any]], name: str, out: Path) -> None:
    from .mission_study import cause, commands
    for r in rows:
        m = r.get("mission")
        scen = out / "runs" / r["experiment"]
        if m is None:
            print(f"{r['experiment']}: {r['label']}: "
                  + ", ".join(f"{k} {v:.4g}" for k, v in r["metrics"].items() if v is not None))
            continue
        closest = ", ".join(f"{c} {d:.2f}" for c, d in m["closest"].items())
        print(f"{r['experiment']}: {r['label']}: {m['outcome']}"
              + ("" if m["success"] else f" -- FAILED: {cause(m)}") + "\n"
              "  mission time " + ("-" if m["mission_time_s"] is None else f"{m['mission_time_s']:.1f} s") + ", "
              f"{m['risk_handlings']} risk handlings, {m['retries']} retries, "
              f"touched {', '.join(m['touched']) or 'nothing'}\n"
              f"  closest approach [m]: {closest}\n"
              f"  in SIL: {commands(name, r['experiment'], r['label'], str(out))[1]}"
              f"  (scenario written in {scen})")


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``vortex-study``."""
    return run_cli(PROG, main_args, argv)


if __name__ == "__main__":
    raise SystemExit(main())
