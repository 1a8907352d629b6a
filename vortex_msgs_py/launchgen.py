"""Generates the ROS 2 launch files of the graph (launch/*.launch.py) from the node list.

The robot has ``launch``/``launch_ros``; this module does not need them: it writes the launch
files as Python source, so that they are committed, installed by setup.py's ``launch/*.py`` glob
and checked against the node list by a test (``--check``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from .contract import RECORDER_LAG_S, expected_subscribers, format_expected
from .graph import NODES, PACKAGE, ROUTE, SUPERVISOR, NodeSpec
from .operator import SIL_OPERATOR

PROG = "python -m vortex_msgs_py.launchgen"
#: The launch files: kind -> what it starts.
KINDS: dict[str, str] = {
    "robot": "the autonomy stack on the vehicle (every node but the simulator)",
    "sil": "the autonomy stack in software-in-the-loop (every node, with the simulator)",
}
#: Where the launch files are committed: launch/ at the repository root.
LAUNCH_DIR = Path(__file__).resolve().parent.parent / "launch"

DEFAULT_SCENARIO = "mission_heads"
DEFAULT_MISSION = "robosub_2019"
DEFAULT_BAG = "vortex_run.mcap"
DISCOVERY_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
#: The Fast DDS profile vortex-sil uses (faster discovery, config/fastdds.xml); SIL file only.
PROFILES_VAR = "FASTRTPS_DEFAULT_PROFILES_FILE"

#: Parameters a node gets from launch arguments, beyond params_file and use_sim_time
#: (node name -> parameter -> launch argument).
LAUNCH_PARAMS: dict[str, dict[str, str]] = {
    "recorder": {"output": "bag"},
    "mission_manager": {"mission_file": "mission_file"},
    "perception": {"scenario_file": "scenario_file"},
    "simulator": {"scenario_file": "scenario_file"},
}
#: Parameter type of each launch argument passed to a node.
ARG_TYPES = {"use_sim_time": "bool", "scenario_file": "str", "bag": "str", "mission_file": "str"}

def launch_nodes(kind: str) -> tuple[NodeSpec, ...]:
    """The nodes of a launch file of ``kind`` ("robot" or "sil"), in start order."""
    if kind not in KINDS:
        raise ValueError(f"unknown launch file kind '{kind}' (known: {', '.join(KINDS)})")
    # The waypoint source stands in for the supervisor on a fixed route (vortex-sil's route
    # scenarios); the launch files run the supervisor.
    return tuple(n for n in NODES if ((kind == "sil" and n.sil) or (kind == "robot" and n.robot))
                 and n.name not in ROUTE)

def launch_path(kind: str, directory: Path = LAUNCH_DIR) -> Path:
    """The file of the launch file of ``kind`` in ``directory``."""
    return Path(directory) / f"vortex_{kind}.launch.py"

def _node_source(n: NodeSpec, names: set[str]) -> list[str]:
    args = {"use_sim_time": "use_sim_time", **LAUNCH_PARAMS.get(n.name, {})}
    params = {k: f"_arg({a!r}, {ARG_TYPES[a]})" for k, a in args.items()}
    comment = [f"        # {n.name}: {n.job}"]
    extra: list[str] = []
    if "simulator" in names and any(p.name == "pairing"
                                    for p in getattr(n.node_class(), "PARAMS", ())):
        # the lockstep handshake (nodes.yaml has the robot's newest pairing)
        params["pairing"] = repr("exact")
    if "simulator" in names:
        # no operator in SIL: released and AUTONOMOUS (nodes.yaml has the robot's safe start)
        declared = {p.name for p in getattr(n.node_class(), "PARAMS", ())}
        params.update({k: repr(v) for k, v in SIL_OPERATOR.items() if k in declared})
    if n.name == "simulator":
        # The simulator is the clock: it publishes /clock from its own steps and must not wait
        # for it. Lockstep waits for the other nodes' subscriptions before the first step.
        params["use_sim_time"] = "False"
        params["wait_for_subscribers"] = repr(format_expected(expected_subscribers(names)))
        if "recorder" in names:
            # the lockstep waits for a recorder that falls behind (no queue overflows)
            params["recorder_lag_s"] = repr(RECORDER_LAG_S)
        comment.append("        # It publishes /clock, so it runs on its own clock; the launch "
                       "ends when it stops")
        comment.append("        # (end of the scenario), which also stops the recorder cleanly.")
        extra.append("            on_exit=[Shutdown(reason='the simulator stopped')],")
    if n.name in SUPERVISOR:
        # A supervisor node that dies is started again; the mission manager resumes from its
        # objective store (config/nodes.yaml: objective_file, resume_window_s).
        comment.append("        # Respawned if it dies (the mission manager resumes its mission).")
        extra.append("            respawn=True, respawn_delay=1.0,")
    parameters = ["            parameters=[node_params_file, params_file, {",
                  *(f"                {k!r}: {v}," for k, v in params.items()),
                  "            }],"]
    return comment + [
        "        Node(",
        f"            package={PACKAGE!r},",
        f"            executable={n.executable!r},",
        f"            name={n.name!r},",
        "            namespace=namespace,",
        *parameters,
        "            output='screen',",
        *extra,
        "        ),",
    ]

def launch_source(kind: str) -> str:
    """The Python source of the launch file of ``kind`` ("robot" or "sil")."""
    nodes = launch_nodes(kind)
    names = {n.name for n in nodes}
    sim = "simulator" in names
    uses = {v for n in nodes for v in LAUNCH_PARAMS.get(n.name, {}).values()}
    args = ["[namespace:=NS]", "[params_file:=FILE]", "[node_params_file:=FILE]",
            "[use_sim_time:=true|false]"]
    if "scenario_file" in uses:
        args.append("[scenario_file:=NAME|FILE]")
    if "mission_file" in uses:
        args.append("[mission_file:=NAME|FILE]")
    if "bag" in uses:
        args.append("[bag:=FILE.mcap]")
    lines = [
        f"# Generated by `{PROG}` from the node list",
        "# (vortex_msgs_py/graph.py) and the topic contract (vortex_msgs_py/contract.py).",
        "# Do not edit: change those and run it again; its --check (and test/msgs/test_launch.py)",
        "# tell whether this file is up to date.",
        f'"""ROS 2 launch file: {KINDS[kind]}.',
        "",
        f"    ros2 launch {PACKAGE} {launch_path(kind).name}",
        f"        {' '.join(args[:4])}",
        *([f"        {' '.join(args[4:])}"] if args[4:] else []),
        "",
        "Every node reads node_params_file (default: the installed config/nodes.yaml: input checks,",
        "watchdog, files) and then params_file (default: config/tuning.yaml, the algorithms'",
        "tuning), one section per node (`/**/<node>`: it applies under any namespace); vortex-sil",
        "also applies a scenario's `tuning:` overrides, this file does not. With namespace:=/manta",
        "every node runs in /manta and the topics are /manta/odometry, ... (they are relative).",
        '"""',
        "import os",
        "",
        "from ament_index_python.packages import get_package_share_directory",
        "from launch import LaunchDescription",
        "from launch.actions import DeclareLaunchArgument"
        + (", SetEnvironmentVariable, Shutdown" if sim else ""),
        "from launch.substitutions import "
        + ("EnvironmentVariable, LaunchConfiguration" if sim else "LaunchConfiguration"),
        "from launch_ros.actions import Node",
        "from launch_ros.parameter_descriptions import ParameterValue",
        "",
        "",
        "def _arg(name, value_type):",
        '    """Launch argument ``name`` as a parameter value of ``value_type`` (one per use)."""',
        "    return ParameterValue(LaunchConfiguration(name), value_type=value_type)",
        "",
        "",
        "def generate_launch_description():",
        f"    config = os.path.join(get_package_share_directory({PACKAGE!r}), 'config')",
        "    params_file = LaunchConfiguration('params_file')",
        "    node_params_file = LaunchConfiguration('node_params_file')",
        "    namespace = LaunchConfiguration('namespace')",
        "    return LaunchDescription([",
        "        DeclareLaunchArgument(",
        "            'namespace', default_value='',",
        "            description='ROS namespace of every node (e.g. /manta; empty: the root); '",
        "                        'the topics are relative to it'),",
        "        DeclareLaunchArgument(",
        "            'params_file', default_value=os.path.join(config, 'tuning.yaml'),",
        "            description='ROS 2 params file of the tuning, one section per node'),",
        "        DeclareLaunchArgument(",
        "            'node_params_file', default_value=os.path.join(config, 'nodes.yaml'),",
        "            description='ROS 2 params file of the nodes\\' run-time parameters'),",
        "        DeclareLaunchArgument(",
        f"            'use_sim_time', default_value={'true' if sim else 'false'!r},",
        "            description=" + (repr("the nodes but the simulator follow its /clock") if sim
                                      else repr("the nodes follow /clock (a bag replay, a "
                                                "simulator elsewhere)")) + "),",
    ]
    if "scenario_file" in uses:
        lines += [
            "        DeclareLaunchArgument(",
            f"            'scenario_file', default_value={DEFAULT_SCENARIO!r},",
            "            description='scenario of the simulator and the perception emulator (its"
            " world)'",
            "                        ': a path, or a name in config/scenarios/'),",
        ]
    if "mission_file" in uses:
        lines += [
            "        DeclareLaunchArgument(",
            f"            'mission_file', default_value={DEFAULT_MISSION!r},",
            "            description='the mission manager\\'s mission: a path, or a name in "
            "config/missions/'),",
        ]
    if "bag" in uses:
        lines += [
            "        DeclareLaunchArgument(",
            f"            'bag', default_value={DEFAULT_BAG!r},",
            "            description='the MCAP file the recorder writes (overwritten)'),",
        ]
    if sim:
        # SIL stays on one machine; on the vehicle the graph spans two computers (perception
        # on the other one), so the robot file leaves the site's discovery setting alone.
        lines += [
            "        # DDS discovery stays on loopback unless the caller set "
            f"{DISCOVERY_VAR}",
            "        # (SIL runs on one machine; the robot launch file leaves the site's "
            "setting alone).",
            "        SetEnvironmentVariable(",
            f"            {DISCOVERY_VAR!r},",
            f"            EnvironmentVariable({DISCOVERY_VAR!r}, default_value='LOCALHOST')),",
        ]
        lines += [
            "        # The fast-discovery profile of vortex-sil unless the caller set a profile.",
            "        SetEnvironmentVariable(",
            f"            {PROFILES_VAR!r},",
            f"            EnvironmentVariable({PROFILES_VAR!r},",
            "                                default_value=os.path.join(config, 'fastdds.xml'))),",
        ]
    for n in nodes:
        lines += _node_source(n, names)
    lines += ["    ])", ""]
    return "\n".join(lines)

def main(argv: Sequence[str] | None = None) -> int:
    """Write launch/vortex_{robot,sil}.launch.py, or with ``--check`` report whether they are
    up to date (exit code 1 if not)."""
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="do not write; exit 1 if a launch file differs from the generated one")
    ap.add_argument("--out", type=Path, default=LAUNCH_DIR,
                    help=f"directory of the launch files (default: {LAUNCH_DIR})")
    a = ap.parse_args(argv)
    stale = []
    for kind in KINDS:
        path, text = launch_path(kind, a.out), launch_source(kind)
        current = path.read_text() if path.is_file() else None
        if current == text:
            continue
        if a.check:
            stale.append(path)
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path}")
    if stale:
        print(f"{PROG}: {', '.join(map(str, stale))} differ(s) from the node list; run `{PROG}` "
              "and commit the result", file=sys.stderr)
        return 1
    return 0

if __name__ == "__main__":
    sys.exit(main())
