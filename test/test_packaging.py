"""The package builds as on the robot (colcon, ament_python) and its console scripts run."""
import json
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from vortex_msgs_py.graph import NODES

from conftest import REPO

PKG = "vortex_autonomy"
SCRIPTS = ("vortex-path", "vortex-allocate", "vortex-closed-loop", "vortex-sil", "vortex-replay",
           "vortex-bag", "vortex-world", "vortex-study", "vortex-preflight")
#: The node scripts (they take --ros-args, not --help).
NODE_SCRIPTS = tuple(n.executable for n in NODES)
VENV_BIN = Path(sys.executable).parent


def test_one_version_and_ament_layout():
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == PKG
    assert root.find("export/build_type").text == "ament_python"
    version = re.search(r'VERSION = "([^"]+)"', (REPO / "setup.py").read_text()).group(1)
    assert root.findtext("version") == version
    assert (REPO / "resource" / PKG).is_file()
    assert "script_dir=$base/lib/" + PKG in (REPO / "setup.cfg").read_text()
    for pkg in ("vortex_guidance", "vortex_control", "vortex_supervisor", "vortex_sim", "vortex_msgs_py",
                "vortex_common"):
        init = (REPO / pkg / "__init__.py").read_text()
        assert init.startswith('"""') and len(init.strip()) > 10, pkg


#: The ROS side of each package: nodes (``*_node.py``) and tools. Everything else is a core and
#: knows no ROS.
ROS_MODULES = {"sil.py", "replay.py", "bagtool.py", "bag_metrics.py", "world_cli.py",
               "report.py", "preflight.py", "preflight_cli.py", "lockstep.py", "attach.py"}


def test_cores_do_not_import_rclpy():
    cores = [p for pkg in ("vortex_guidance", "vortex_control", "vortex_sim", "vortex_supervisor",
                           "vortex_common")
             for p in (REPO / pkg).glob("*.py")
             if p.name not in ROS_MODULES and not p.name.endswith("_node.py")]
    assert len(cores) > 10
    for p in cores:
        assert not re.search(r"^\s*(import rclpy|from rclpy|import vortex_msgs_py|from vortex_msgs_py)",
                             p.read_text(), re.M), p


@pytest.mark.parametrize("script", SCRIPTS)
def test_console_scripts_in_venv(script):
    exe = VENV_BIN / script
    assert exe.is_file(), f"{exe} missing: is the package installed into the venv?"
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "usage" in out.stdout


@pytest.mark.sil
@pytest.mark.skipif(shutil.which("colcon", path=str(VENV_BIN)) is None, reason="colcon not installed")
def test_colcon_build_and_built_scripts_run(tmp_path):
    src = tmp_path / "ws" / "src" / PKG
    src.mkdir(parents=True)
    for name in ("package.xml", "setup.py", "setup.cfg"):
        shutil.copy(REPO / name, src)
    for name in ("resource", "config", "launch", "vortex_guidance", "vortex_control",
                 "vortex_supervisor", "vortex_sim", "vortex_msgs_py", "vortex_common"):
        shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    ws = tmp_path / "ws"
    env = dict(os.environ, PATH=f"{VENV_BIN}:{os.environ['PATH']}")
    build = subprocess.run([str(VENV_BIN / "colcon"), "build"], cwd=ws, env=env,
                           capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    prefix = ws / "install" / PKG
    libexec = prefix / "lib" / PKG
    for script in SCRIPTS + NODE_SCRIPTS:
        assert (libexec / script).is_file(), script
    assert (prefix / "share" / PKG / "config" / "fastdds.xml").is_file()
    assert (prefix / "share" / PKG / "config" / "vehicle.yaml").is_file()
    assert (prefix / "share" / PKG / "config" / "worlds" / "robosub_2019.yaml").is_file()
    assert (prefix / "share" / PKG / "package.xml").is_file()
    assert (prefix / "share" / PKG / "launch" / "vortex_robot.launch.py").is_file()
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PKG).is_file()
    # Run the built scripts the way a robot does: source the workspace, run from elsewhere.
    probe = (f"export AMENT_PREFIX_PATH={VENV_BIN.parent}; source {ws}/install/setup.bash; cd /; "
             f"{libexec}/vortex-allocate --wrench 10,0,0,0,0,0 --json && "
             f"{libexec}/vortex-path --waypoints '0,0 5,1 9,4' --lambda 0.5 --samples 3 "
             f"--json {tmp_path}/p.json && {libexec}/vortex-world robosub_2019_b > /dev/null && "
             f"python3 -c 'import vortex_control, vortex_sim.model as m; print(vortex_control.__file__)'")
    run = subprocess.run(["bash", "-c", probe], capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, VORTEX_CONFIG_DIR=""))
    assert run.returncode == 0, run.stderr
    lines = run.stdout.strip().splitlines()
    alloc = json.loads("\n".join(lines[:-1]))
    assert len(alloc) == 1 and len(alloc[0]["forces"]) == 8
    assert alloc[0]["achieved"][0] == pytest.approx(10.0)
    assert lines[-1].startswith(str(prefix)), "the built package, not the source tree, was imported"
    assert len(json.loads((tmp_path / "p.json").read_text())["segments"]) == 2
    # The whole graph from the install space: vortex-sil finds the node scripts beside itself
    # and the scenario and the Fast DDS profile in share/.
    sil = (f"export AMENT_PREFIX_PATH={VENV_BIN.parent}; source {ws}/install/setup.bash; cd /; "
           f"{libexec}/vortex-sil --scenario path_a --duration 2 --record {tmp_path}/b.mcap")
    run = subprocess.run(["bash", "-c", sil], capture_output=True, text=True, timeout=180,
                         env=dict(os.environ, VORTEX_CONFIG_DIR="", ROS_DOMAIN_ID="149",
                                  ROS_LOG_DIR=str(tmp_path / "log")))
    assert run.returncode == 0, run.stdout + run.stderr
    assert "0 lost" in run.stdout and (tmp_path / "b.mcap").is_file()


#: How each imported top-level module is named as a rosdep key (package.xml): ROS packages by
#: their own name; Python packages by their system key, or by a ``*-pip`` key defined in
#: rosdep/vortex_autonomy.yaml with the PyPI names of requirements.txt. A new import that is
#: not in this table fails the test below: add its key here and to package.xml.
ROSDEP_KEYS = {
    **{m: m for m in ("rclpy", "rcl_interfaces", "builtin_interfaces", "std_msgs", "std_srvs",
                      "geometry_msgs", "nav_msgs", "sensor_msgs", "rosgraph_msgs",
                      "diagnostic_msgs", "visualization_msgs", "ament_index_python", "launch",
                      "launch_ros", "rosidl_parser")},
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm", "pytest": "python3-pytest",
    "transitions": "python3-transitions-pip", "mcap": "python3-mcap-pip",
    "mcap_ros2": "python3-mcap-ros2-support-pip", "distributed": "python3-dask-distributed-pip",
    "dask": "python3-dask-distributed-pip", "rosbags": "python3-rosbags-pip",
    "foxglove": "python3-foxglove-sdk-pip",
    "xdist": "python3-pytest-xdist",
}
#: Dependencies no module imports: what runs the launch files (`ros2 launch`) and the linter the
#: suite runs (test_lint.py).
INDIRECT = {"ros2launch", "python3-ruff-pip"}
#: This repository's own modules (packages, and the tests' helpers).
OWN = {"vortex_common", "vortex_control", "vortex_guidance", "vortex_msgs_py", "vortex_sim",
       "vortex_supervisor", "conftest", "rosutil", "missionutil",
       "worldchecks"}


def imported_modules(files) -> dict[str, set[str]]:
    """Top-level modules the files import (absolute imports; not the standard library, not
    ours, not the tests importing each other) -> the files that do."""
    import ast
    out: dict[str, set[str]] = {}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0
                     and node.module else [])
            for n in names:
                top = n.split(".")[0]
                if top not in sys.stdlib_module_names and top not in OWN \
                        and not top.startswith("test_"):
                    out.setdefault(top, set()).add(f.name)
    return out


def package_xml_deps() -> dict[str, set[str]]:
    root = ET.parse(REPO / "package.xml").getroot()
    return {kind: {e.text.strip() for e in root.findall(kind)}
            for kind in ("depend", "exec_depend", "test_depend", "build_depend")}


#: The SIL and its tools: not on the robot, so what only they import is a test_depend (and the
#: "sil" extra of setup.py), not an exec_depend.
SIL_PACKAGES = ("vortex_sim",)
#: Imports of robot modules that only an optional switch needs (``vortex-path --png``); the
#: module says what to install when it is missing.
OPTIONAL_ON_ROBOT = {"vortex_guidance/cli.py": {"matplotlib"}}


def test_package_xml_names_every_import_of_the_package_the_launch_files_and_the_tests():
    """`rosdep install --from-paths -t exec` on a Jazzy robot must bring everything the
    robot's modules import (before: sensor_msgs, builtin_interfaces, rcl_interfaces,
    ament_index_python, launch, launch_ros, the mcap libraries, transitions, rosbags were
    missing), and the SIL's and the tests' imports are run or test dependencies."""
    deps = package_xml_deps()
    run = deps["depend"] | deps["exec_depend"]
    robot = [p for pkg in OWN - set(SIL_PACKAGES) if (REPO / pkg).is_dir()
             for p in (REPO / pkg).rglob("*.py")]
    robot_imports = imported_modules(robot + list((REPO / "launch").glob("*.py")))
    for rel, optional in OPTIONAL_ON_ROBOT.items():
        for m in optional:
            robot_imports.get(m, set()).discard(Path(rel).name)
    robot_imports = {m: f for m, f in robot_imports.items() if f}
    sil_imports = imported_modules([p for pkg in SIL_PACKAGES for p in (REPO / pkg).rglob("*.py")])
    test_imports = imported_modules(list((REPO / "test").rglob("*.py")))
    every = set(robot_imports) | set(sil_imports) | set(test_imports)
    unknown = sorted(every - set(ROSDEP_KEYS))
    assert not unknown, f"imports without a rosdep key in ROSDEP_KEYS: {unknown}"
    missing = {m: ROSDEP_KEYS[m] for m in robot_imports if ROSDEP_KEYS[m] not in run}
    assert not missing, f"run dependencies missing from package.xml: {missing}"
    missing = {m: ROSDEP_KEYS[m] for m in set(sil_imports) | set(test_imports)
               if ROSDEP_KEYS[m] not in run | deps["test_depend"]}
    assert not missing, f"SIL or test dependencies missing from package.xml: {missing}"
    used = {ROSDEP_KEYS[m] for m in every} | INDIRECT
    stale = (run | deps["test_depend"]) - used
    assert not stale, f"package.xml dependencies nothing imports: {sorted(stale)}"
    not_robot = run - {ROSDEP_KEYS[m] for m in robot_imports} - INDIRECT
    assert not not_robot, f"exec_depend that only the SIL or the tests import: {sorted(not_robot)}"


def test_the_pip_keys_are_defined_and_pinned():
    """Every ``*-pip`` key of package.xml is defined in rosdep/vortex_autonomy.yaml for Debian
    and Ubuntu, and each of its PyPI packages is pinned in requirements.txt."""
    import yaml
    defs = yaml.safe_load((REPO / "rosdep" / "vortex_autonomy.yaml").read_text())
    pinned = {line.split("==")[0].split("[")[0].strip().lower()
              for line in (REPO / "requirements.txt").read_text().splitlines()
              if "==" in line and not line.startswith("#")}
    deps = package_xml_deps()
    keys = {k for kind in deps.values() for k in kind if k.endswith("-pip")}
    assert keys and keys <= set(defs), sorted(keys - set(defs))
    for key in keys:
        for os_name in ("debian", "ubuntu"):
            pkgs = defs[key][os_name]["pip"]["packages"]
            assert pkgs and all(p.lower() in pinned for p in pkgs), (key, os_name, pkgs)


@pytest.mark.ros
def test_a_second_test_run_waits_for_the_first():
    # this session holds the suite lock (conftest.py: marked ros, so its selection takes it):
    # a second test run on the same machine says so and waits instead of sharing the ROS
    # tests' domains with this one
    if not os.access("/tmp", os.W_OK):
        pytest.skip("no writable /tmp: the runs are not serialised")
    code = ("import sys; sys.path.insert(0, 'test'); import conftest; "
            "conftest.acquire_suite_lock()")
    p = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stderr=subprocess.PIPE,
                         stdout=subprocess.DEVNULL, text=True)
    try:
        line = p.stderr.readline()
    finally:
        p.kill()
        p.wait()
    # (the holder is this process, or with pytest-xdist the controller of its workers)
    assert "another test run" in line and any(f"PID {pid})" in line
                                              for pid in (os.getpid(), os.getppid())), line
