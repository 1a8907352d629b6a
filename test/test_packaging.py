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
           "vortex-bag", "vortex-world", "vortex-study")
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
               "report.py"}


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
