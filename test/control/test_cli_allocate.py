"""The vortex-allocate console tool: JSON schema and values against ThrustAllocator, table output,
one-line errors with exit code 2."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vortex_control.allocation import DEFAULT_PRIORITY, ThrustAllocator
from vortex_control.cli import allocate_main

from conftest import REPO

WRENCHES = ["10,0,0,0,0,0", "-200,50,0,0,0,10", "0,0,20,1,-1,0", "60,60,0,0,0,0"]


def stack_allocator(thrusters, disabled=()):
    """The allocator of config/tuning.yaml (range weights, heave/roll/pitch > yaw > surge/sway),
    the CLI's default."""
    return ThrustAllocator.from_params(thrusters, disabled, dof_weights="range",
                                       priority=DEFAULT_PRIORITY)


def run_json(capsys, argv):
    assert allocate_main(argv) == 0
    out, err = capsys.readouterr()
    assert err == ""
    return json.loads(out)


def test_json_schema_and_values(capsys, vehicle):
    argv = ["--json"]
    for w in WRENCHES:
        argv += ["--wrench", w]
    data = run_json(capsys, argv)
    assert isinstance(data, list) and len(data) == len(WRENCHES)
    alloc = stack_allocator(vehicle.thrusters)
    for entry, w in zip(data, WRENCHES):
        assert set(entry) == {"forces", "achieved", "saturated"}
        assert len(entry["forces"]) == 8 and len(entry["achieved"]) == 6
        assert all(isinstance(x, float) for x in entry["forces"] + entry["achieved"])
        assert isinstance(entry["saturated"], bool)
        r = alloc.allocate(np.array([float(x) for x in w.split(",")]))
        assert_allclose(entry["forces"], r.f, rtol=0, atol=1e-12)
        assert_allclose(entry["achieved"], r.tau, rtol=0, atol=1e-12)
        assert entry["saturated"] == r.saturated
    assert [e["saturated"] for e in data] == [False, True, False, True]


def test_negative_first_component_needs_no_equals_sign(capsys):
    # argparse alone would take "-200,..." for an option
    a = run_json(capsys, ["--json", "--wrench", "-200,50,0,0,0,10", "--priority", "none"])
    b = run_json(capsys, ["--json", "--wrench=-200,50,0,0,0,10", "--priority=none"])
    assert a == b
    assert_allclose(a[0]["achieved"][5], 0.0, atol=1e-9)      # range-weighted: yaw given up
    c = run_json(capsys, ["--json", "--wrench", "-200,50,0,0,0,10"])
    assert_allclose(c[0]["achieved"][5], 10.0, atol=1e-9)      # the default keeps the yaw


def test_weights_and_priority_options(capsys, vehicle):
    # The example, with each setting (see test_allocation for the closed form).
    w = "200,0,0,0,0,30"
    plain = run_json(capsys, ["--json", "--wrench", w, "--weights", "none", "--priority",
                              "none"])
    assert_allclose(plain[0]["achieved"], [89.88, 0, 0, 0, 0, 0], atol=1e-9)
    assert_allclose(run_json(capsys, ["--json", "--wrench", w])[0]["achieved"],
                    [19.88, 0, 0, 0, 0, 30.0], atol=1e-9)
    # speed first: the surge maximum again
    fast = run_json(capsys, ["--json", "--wrench", w, "--priority", "surge,sway > yaw > Z,K,M"])
    assert_allclose(fast[0]["achieved"][0], 89.88, atol=1e-9)
    explicit = run_json(capsys, ["--json", "--wrench", w, "--weights", "0,0,0,0,0,0"])
    assert explicit == run_json(capsys, ["--json", "--wrench", w, "--weights", "range"])
    c = [1, 1, 1, 4, 1, 1, 1, 1]
    got = run_json(capsys, ["--json", "--wrench", "5,-3,2,0,0,1", "--thruster-weights",
                            ",".join(map(str, c))])
    ref = ThrustAllocator.from_params(vehicle.thrusters, dof_weights="range",
                                      priority=DEFAULT_PRIORITY, thruster_weights=c)
    assert_allclose(got[0]["forces"], ref.allocate(np.array([5.0, -3, 2, 0, 0, 1])).f,
                    atol=1e-12)


def test_health_option(capsys, vehicle):
    health = [1, 0.5, 1, 1, 1, 1, 1, 0]
    data = run_json(capsys, ["--json", "--wrench", "50,0,60,0,0,10", "--health",
                             ",".join(map(str, health))])
    r = stack_allocator(vehicle.thrusters).with_health(health).allocate(
        np.array([50.0, 0, 60, 0, 0, 10]))
    assert_allclose(data[0]["forces"], r.f, atol=1e-12)
    assert data[0]["forces"][7] == 0.0 and abs(data[0]["forces"][1]) <= 0.5 * 34.8


def test_disable_gives_zero_force(capsys, vehicle):
    data = run_json(capsys, ["--json", "--wrench", "20,0,0,0,0,5", "--disable", "0,5"])
    assert data[0]["forces"][0] == 0.0 and data[0]["forces"][5] == 0.0
    r = stack_allocator(vehicle.thrusters, (0, 5)).allocate(np.array([20.0, 0, 0, 0, 0, 5]))
    assert_allclose(data[0]["forces"], r.f, atol=1e-12)


def test_vehicle_option(capsys, tmp_path):
    # A vehicle file with 20 N thrusters: the surge maximum scales with the bounds.
    text = (REPO / "config" / "vehicle.yaml").read_text()
    text = text.replace("force_max_N: 34.8", "force_max_N: 20.0")
    path = tmp_path / "weak.yaml"
    path.write_text(text)
    data = run_json(capsys, ["--json", "--vehicle", str(path), "--wrench", "500,0,0,0,0,0",
                             "--weights", "none"])
    assert_allclose(data[0]["achieved"][0], 1.4 * (20.0 + 29.4), atol=1e-9)


def test_table_output(capsys):
    assert allocate_main(["--wrench", "10,0,0,0,0,0", "--wrench", "500,0,0,0,0,0",
                          "--limits"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    assert "wrench 0: attained" in out and "wrench 1: SATURATED" in out
    assert "requested" in out and "achieved" in out and "force [N]" in out
    assert "largest attainable pure wrench" in out and "89.880" in out and "-117.600" in out
    assert "-0.000" not in out


def test_limits_alone(capsys):
    assert allocate_main(["--limits", "--disable", "1"]) == 0
    out, _ = capsys.readouterr()
    assert "positive" in out and "negative" in out


@pytest.mark.parametrize("argv, fragment", [
    (["--wrench", "1,2,x,4,5,6"], "not a comma-separated list of numbers"),
    (["--wrench", "1,2,3"], "has 3 numbers, expected 6"),
    (["--wrench", "nan,0,0,0,0,0"], "NaN or infinity"),
    (["--wrench", "0,0,0,0,0,0", "--disable", "8"], "out of range 0..7"),
    (["--wrench", "0,0,0,0,0,0", "--disable", "a"], "is not an integer"),
    (["--wrench", "0,0,0,0,0,0", "--disable", "2,2"], "given twice"),
    (["--wrench", "0,0,0,0,0,0", "--vehicle", "/nonexistent/vehicle.yaml"], "no such file"),
    ([], "at least one --wrench"),
    (["--json", "--limits", "--wrench", "0,0,0,0,0,0"], "--limits"),
    (["--wrench", "0,0,0,0,0,0", "--priority", "yaw > surge"], "--priority: every DOF"),
    (["--wrench", "0,0,0,0,0,0", "--priority", "yaw > spin"], "--priority: unknown DOF 'spin'"),
    (["--wrench", "0,0,0,0,0,0", "--weights", "1,1,1"], "--weights: '1,1,1' has 3 numbers"),
    (["--wrench", "0,0,0,0,0,0", "--weights", "1,1,1,1,1,-1"], "--weights: expected 6 finite"),
    (["--wrench", "0,0,0,0,0,0", "--weights", "units"], "--weights: 'units' is not"),
    (["--wrench", "0,0,0,0,0,0", "--thruster-weights", "1,1"], "expected 8"),
    (["--wrench", "0,0,0,0,0,0", "--thruster-weights", "1,1,1,1,1,1,1,0"],
     "--thruster-weights: must be finite and > 0"),
    (["--wrench", "0,0,0,0,0,0", "--health", "1,1,1,1,1,1,1,1.5"], "--health: "),
    (["--wrench", "0,0,0,0,0,0", "--health", "1,1"], "--health: '1,1' has 2 numbers"),
    (["--wrench", "0,0,0,0,0,0", "--tuning", "/nonexistent.yaml"], "no such file"),
])
def test_user_mistakes_are_one_line_exit_2(capsys, argv, fragment):
    assert allocate_main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("vortex-allocate: error: ")
    assert fragment in lines[0]
    assert "Traceback" not in err


def test_argparse_errors_exit_2(capsys):
    assert allocate_main(["--wrench", "0,0,0,0,0,0", "--bogus"]) == 2
    _, err = capsys.readouterr()
    assert err.strip() == "vortex-allocate: error: unrecognized arguments: --bogus"   # one line


def test_help_exits_0(capsys):
    assert allocate_main(["--help"]) == 0
    assert "--wrench" in capsys.readouterr().out


def _console_script():
    script = Path(sys.executable).with_name("vortex-allocate")
    assert script.is_file(), f"console script not installed next to {sys.executable}"
    return str(script)


def test_console_script(vehicle):
    proc = subprocess.run([_console_script(), "--json", "--wrench", "-200,50,0,0,0,10",
                           "--wrench", "1,2,3,0.1,0.2,0.3"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    alloc = stack_allocator(vehicle.thrusters)
    for entry, tau in zip(data, ([-200.0, 50, 0, 0, 0, 10], [1.0, 2, 3, 0.1, 0.2, 0.3])):
        assert_allclose(entry["forces"], alloc.allocate(np.array(tau)).f, atol=1e-12)

    proc = subprocess.run([_console_script(), "--wrench", "1,2"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.strip().splitlines() == [
        "vortex-allocate: error: --wrench: '1,2' has 2 numbers, expected 6"]


def test_module_entry_point():
    proc = subprocess.run([sys.executable, "-m", "vortex_control.cli", "--wrench", "x"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("vortex-allocate: error: ")


def test_bad_tuning_file_names_the_file_and_field(capsys, tmp_path):
    text = (REPO / "config" / "tuning.yaml").read_text()
    bad = tmp_path / "tuning.yaml"
    bad.write_text(text.replace('priority: "heave,roll,pitch > yaw > surge,sway"',
                                'priority: "heave > yaw"'))
    assert allocate_main(["--wrench", "0,0,0,0,0,0", "--tuning", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"vortex-allocate: error: {bad}: thrust_allocator.priority: ")
    assert len(err.splitlines()) == 1
