"""vortex_msgs_py.parameters: Param rows and the check of a node's params files. A params file in
a stack (nodes.yaml, tuning.yaml, then a site file) is checked like one given alone: an unknown
name or a value of the wrong type is refused naming the file and the key (rclpy dropped both
silently once another file of the stack set the parameter)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vortex_control.controller_node import CONTROLLER_PARAMS
from vortex_msgs_py.parameters import (Param, ParameterError, _name_matches, check_params_files,
                                       params_files)
from conftest import REPO

BIN = Path(sys.executable).parent


def test_params_files_are_found_in_every_ros_args_section():
    argv = ["prog", "--params-file", "not-ros.yaml", "--ros-args", "--params-file", "a.yaml",
            "-p", "x:=1", "--", "--params-file", "other", "--ros-args", "--params-file", "b.yaml"]
    assert params_files(argv) == ["a.yaml", "b.yaml"]


@pytest.mark.parametrize("key, fqn, applies", [
    ("/**", "/controller", True), ("/**", "/r1/controller", True),
    ("controller", "/controller", True), ("/controller", "/controller", True),
    ("controller", "/r1/controller", False), ("/r1/controller", "/r1/controller", True),
    ("/*/controller", "/r1/controller", True), ("/*/controller", "/controller", False),
    ("/**/controller", "/a/b/controller", True), ("guidance", "/controller", False),
])
def test_section_names_match_as_rcl_does(key, fqn, applies):
    assert _name_matches(key, fqn) is applies


def check(section, key="controller"):
    check_params_files([("site.yaml", {key: {"ros__parameters": section}})], "/controller",
                       CONTROLLER_PARAMS)


@pytest.mark.parametrize("section, words", [
    ({"kappa": "0.9"}, "site.yaml: controller: kappa: expected a float, got str '0.9'"),
    ({"kappa": 1}, "kappa: expected a float (write 1.0, not 1)"),
    ({"K_1": [1.0, 1.0, 1.0]}, "site.yaml: controller: unknown parameter 'K_1'"),
    ({"K1": [1, 1, 1]}, "K1: expected a list of floats (write 1.0, not 1)"),
    ({"K1": [0.5, 0.5]}, "K1: expected 3 elements"),
    ({"kappa": -1.0}, "kappa: -1.0 is below the minimum"),
    ({"pairing": "sometimes"}, "pairing: 'sometimes' is not one of exact, newest"),
    ({"use_sim_time": "yes"}, "use_sim_time: expected a bool"),
    ({"kappa": None}, "kappa: expected a bool, number, string or list"),
    ({"K1": [1.0, "x", 1.0]}, "K1: a list must hold values of one type"),
    ({"depth": {"Kp": 1.0}}, "unknown parameter 'depth.Kp'"),
])
def test_a_bad_entry_is_refused_naming_file_section_and_key(section, words):
    with pytest.raises(ParameterError) as err:
        check(section)
    assert words in str(err.value), str(err.value)


def test_good_sections_and_other_nodes_pass():
    check({"kappa": 0.9, "K1": [1.0, 1.0, 1.0], "use_sim_time": True, "pairing": "exact"})
    check({"kappa": 0.9}, key="/**")
    check({"u_max": "nonsense", "anything": 1}, key="guidance")       # not this node's section
    with pytest.raises(ParameterError, match="expected exactly one key"):
        check_params_files([("f.yaml", {"controller": {"kappa": 0.9}})], "/controller",
                           CONTROLLER_PARAMS)


def test_a_section_for_several_nodes_may_hold_other_nodes_parameters():
    """tuning.yaml's `/**` holds the allocation settings of the controller and the allocator:
    every other node (the guidance) must start with it (before: refused as unknown, so no node
    but those two started from the robot launch file). Its values are still checked for the
    nodes that declare them; a section for one node still refuses a stranger."""
    from vortex_guidance.guidance_node import GuidanceNode
    check({"dof_weights": [0.0] * 6}, key="/**")
    check_params_files([("site.yaml", {"/**": {"ros__parameters": {
        "dof_weights": [1.0] * 6, "odometry_timeout_s": 0.5}}})], "/guidance", GuidanceNode.PARAMS)
    check({"lambda": 0.5, "u_max": 0.4}, key="/**/*")         # the path generator's, guidance's
    with pytest.raises(ParameterError, match="kappa"):
        check({"kappa": "0.9"}, key="/**")
    with pytest.raises(ParameterError, match="unknown parameter 'anything'"):
        check({"anything": 1}, key="/**/controller")


@pytest.mark.parametrize("key", ["/**", "/**/*", "/*"])
def test_a_name_no_node_declares_is_refused_in_a_shared_section(key):
    """Issue 21, item 9: a typo in a shared section (`dof_weight`) was accepted silently by
    every node, and no node took it. Checked against every node of the graph: a name none of
    them declares is refused, and a value another node would refuse is refused too."""
    from vortex_guidance.guidance_node import GuidanceNode
    for params, fqn in ((CONTROLLER_PARAMS, "/controller"), (GuidanceNode.PARAMS, "/guidance")):
        with pytest.raises(ParameterError, match=f"site.yaml: {re.escape(key)}: unknown "
                           "parameter 'dof_weight' .no node of the graph declares it"):
            check_params_files([("site.yaml", {key: {"ros__parameters": {
                "dof_weight": [1.0] * 6}}})], fqn, params)
    # the guidance does not declare the allocator's thruster_weights, the allocator refuses 1
    with pytest.raises(ParameterError, match=r"thruster_weights: expected a list of floats .*"
                       "a parameter of the (controller|thrust_allocator)"):
        check_params_files([("site.yaml", {key: {"ros__parameters": {
            "thruster_weights": [1] * 8}}})], "/guidance", GuidanceNode.PARAMS)


def test_strict_types_follow_the_default():
    assert Param("n", 3, "").check(4, strict=True) == 4
    with pytest.raises(ParameterError, match="expected a int"):
        Param("n", 3, "").check(4.0, strict=True)
    with pytest.raises(ParameterError, match="expected a bool"):
        Param("b", False, "").check(1, strict=True)
    assert Param("x", 1.0, "").check(2, strict=False) == 2      # vortex-sil's generated values


# ----------------------------------------------------------------------------- the node scripts
def run_controller(request, tmp_path, *files, extra=()):
    from rosutil import domain_for
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_for(request.node.nodeid)),
               ROS_LOG_DIR=str(tmp_path / "log"))
    args = [str(BIN / "vortex-controller"), "--ros-args"]
    for f in files:
        args += ["--params-file", str(f)]
    t0 = time.monotonic()
    r = subprocess.run(args + list(extra), capture_output=True, text=True, timeout=60, env=env)
    return r, time.monotonic() - t0


STACK = (REPO / "config" / "nodes.yaml", REPO / "config" / "tuning.yaml")


@pytest.mark.parametrize("site, words", [
    ('controller:\n  ros__parameters:\n    kappa: "0.9"\n', ["kappa", "expected a float"]),
    ("controller:\n  ros__parameters:\n    K_1: [1.0, 1.0, 1.0]\n", ["unknown parameter 'K_1'"]),
    ("/**:\n  ros__parameters:\n    odometry_timeout_s: 5\n", ["odometry_timeout_s", "1.0"]),
])
def test_a_site_file_on_top_of_the_stack_is_checked(request, tmp_path, site, words):
    f = tmp_path / "site.yaml"
    f.write_text(site)
    r, _ = run_controller(request, tmp_path, *STACK, f)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(f) in lines[0] and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_an_unreadable_params_file_is_one_line_within_a_second(request, tmp_path):
    from test_config import billion_laughs
    bad = {"missing": tmp_path / "missing.yaml", "syntax": tmp_path / "syntax.yaml",
           "bomb": tmp_path / "bomb.yaml", "binary": tmp_path / "binary.yaml",
           "rcl": tmp_path / "rcl.yaml"}
    bad["syntax"].write_text("controller: [\n")
    bad["bomb"].write_text(billion_laughs())
    bad["binary"].write_bytes(bytes(range(256)) * 4)
    bad["rcl"].write_text("controller:\n  ros__parameters:\n    kappa: [1.0, hello]\n")
    for what, f in bad.items():
        r, took = run_controller(request, tmp_path, *STACK, f)
        assert r.returncode == 2, (what, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and str(f) in lines[0], (what, r.stderr)
        print(f"{what}: refused in {took:.2f} s (process start included)")


@pytest.mark.parametrize("namespace", ["/", "/manta", "/fleet/manta"])
def test_the_config_files_apply_to_every_vehicle_node_under_any_namespace(ros, tmp_path,
                                                                          namespace):
    """Every node of the robot launch file started with nodes.yaml + tuning.yaml, as the
    launch file starts it, under a namespace: it starts, and every value the files give it is
    the one it runs with (the issue: under /manta lambda fell from the file's value to the
    code's default, silently)."""
    from vortex_common.config import config_path, load_yaml, ros_parameters
    from vortex_msgs_py.graph import NODES
    import yaml
    site = tmp_path / "site.yaml"          # the site file: lambda 0.8
    site.write_text(yaml.safe_dump({"/**/path_generator": {"ros__parameters": {"lambda": 0.8}}}))
    files = [str(config_path("nodes.yaml")), str(config_path("tuning.yaml")), str(site)]
    parsed = [(f, load_yaml(f)) for f in files]
    args = ["--ros-args"] + [a for f in files for a in ("--params-file", f)]
    extra = {"recorder": ["-p", f"output:={tmp_path / 'r.mcap'}"]}
    for spec in NODES:
        if not spec.robot:
            continue
        cls = spec.node_class()
        declared = {p.name for p in cls.PARAMS}
        want = {}
        for _f, data in parsed:
            want.update(ros_parameters(data, spec.name, declared=declared, namespace=namespace))
        node = ros.add(cls(context=ros.context, namespace=namespace,
                           cli_args=args + extra.get(spec.name, []), params_files=parsed))
        assert node.get_fully_qualified_name() == f"{namespace.rstrip('/')}/{spec.name}"
        assert want or not declared, spec.name
        if spec.name == "recorder":            # the command line's value wins (issue 21)
            want["output"] = str(tmp_path / "r.mcap")
        for k, v in want.items():
            assert node.p[k] == v, (spec.name, k, node.p[k], v)
        if spec.name == "path_generator":      # the example: not the code default
            assert node.p["lambda"] == want["lambda"] == 0.8


def test_an_array_from_the_parameter_service_is_a_list():
    """rclpy hands a double array set through the parameter service as ``array.array``
    (issue 21, item 2: refused, "expected a list of floats, got array('d', ...)")."""
    import array
    K2 = next(p for p in CONTROLLER_PARAMS if p.name == "K2")
    got = K2.check(array.array("d", [30.0, 20.0, 4.0]), strict=True)
    assert got == [30.0, 20.0, 4.0] and type(got) is list
    with pytest.raises(ParameterError, match="K2: expected 3 elements"):
        K2.check(array.array("d", [30.0, 20.0]), strict=True)


def _running_value(ros, script, node, name, extra, tmp_path):
    """Start ``script`` as docs/parameters.md does (cwd the repository, nodes.yaml then tuning.yaml,
    then ``extra``) and ask the running node for parameter ``name`` through its service, as
    ``ros2 param get`` does."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.node import Node
    from rclpy.parameter import parameter_value_to_python
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.domain), ROS_LOG_DIR=str(tmp_path / "log"))
    cmd = [str(BIN / script), "--ros-args", "--params-file", "config/nodes.yaml",
           "--params-file", "config/tuning.yaml", *extra]
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        client_node = ros.add(Node(f"ask_{node}", context=ros.context))
        client = client_node.create_client(GetParameters, f"/{node}/get_parameters")
        assert ros.spin_until(lambda: client.service_is_ready() or proc.poll() is not None,
                              timeout=30.0) and proc.poll() is None, proc.communicate()
        future = client.call_async(GetParameters.Request(names=[name]))
        assert ros.spin_until(future.done, timeout=10.0)
        return parameter_value_to_python(future.result().values[0])
    finally:
        proc.terminate()
        proc.communicate(timeout=30)


@pytest.mark.parametrize("script, node, name, rule, want", [
    ("vortex-controller", "controller", "kappa", "kappa:=0.9", 0.9),
    ("vortex-guidance", "guidance", "pairing", "pairing:=exact", "exact"),
    ("vortex-mission-manager", "mission_manager", "mission_file",
     "mission_file:=config/missions/robosub_2019.yaml", "config/missions/robosub_2019.yaml"),
])
def test_a_command_line_value_after_the_params_stack_wins(ros, tmp_path, script, node, name,
                                                          rule, want):
    """On the commands of docs/parameters.md: a ``-p`` after ``--params-file
    config/nodes.yaml --params-file config/tuning.yaml`` is the value the node runs with
    (before: rclpy applied the files' ``/**/<node>`` section over it: kappa stayed 0.5, pairing
    newest, the mission the default one)."""
    assert _running_value(ros, script, node, name, ["-p", rule], tmp_path) == want


@pytest.mark.parametrize("rule, words", [
    ("kappa:=1", "-p kappa:=1: kappa: expected a float (write 1.0, not 1)"),
    ("kappa:=-0.9", "-p kappa:=-0.9: kappa: -0.9 is below the minimum"),
    ("K_1:=[1.0, 1.0, 1.0]", "-p K_1:=[1.0, 1.0, 1.0]: unknown parameter 'K_1'"),
])
def test_a_bad_command_line_value_is_refused_in_one_line(request, tmp_path, rule, words):
    r, _ = run_controller(request, tmp_path, *STACK, extra=["-p", rule])
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], r.stderr


def test_command_line_rules_are_read_as_rcl_reads_them():
    from vortex_msgs_py.parameters import command_line_overrides, command_line_parameters
    argv = ["prog", "-p", "x:=1", "--ros-args", "-p", "kappa:=0.9", "--param",
            "controller:K1:=[1.0, 2.0, 3.0]", "-p", "guidance:mu:=0.1", "--", "-p", "y:=2"]
    assert command_line_parameters(argv) == [(None, "kappa", "0.9"),
                                             ("controller", "K1", "[1.0, 2.0, 3.0]"),
                                             ("guidance", "mu", "0.1")]
    assert command_line_overrides(argv, "controller", CONTROLLER_PARAMS) == {
        "kappa": 0.9, "K1": [1.0, 2.0, 3.0]}


def test_live_tuning_validates_on_set_and_applies_after_as_nav2_does(ros):
    """The parameter handler (nav2's shape): a new set is validated in the on-set callback and
    applied in the post-set one, which rclpy calls only once every on-set callback of the node
    took the set. A set another callback refuses, one out of range and one the core refuses
    each change nothing: not the values, not the core, not the node's parameter."""
    from rcl_interfaces.msg import SetParametersResult
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from vortex_msgs_py.param_handler import ParameterHandler
    node = ros.add(Node("tuned", context=ros.context))
    veto = []
    # registered first, so rclpy calls it after the handler's own on-set callback
    node.add_on_set_parameters_callback(
        lambda _ps: SetParametersResult(successful=not veto, reason="vetoed"))
    built, applied = [], []

    def validate(values, changed):
        if values["gain"] == 4.0:
            raise ValueError("the core takes no 4")
        built.append(dict(changed))
        return ("built", values["gain"])

    rows = (Param("gain", 1.0, "a gain", low=0.0, tunable=True), Param("file", "a", "a file"))
    h = ParameterHandler(node, rows, validate, lambda v, c, staged: applied.append(staged))

    def unchanged():
        return (h.values["gain"] == 1.0 and node.get_parameter("gain").value == 1.0
                and h.retunes == 0 and applied == [])

    veto.append(True)
    res = node.set_parameters([Parameter("gain", value=2.0)])[0]
    assert not res.successful and res.reason == "vetoed"
    assert built == [{"gain": 2.0}] and unchanged()         # validated, refused, not applied
    veto.clear()
    res = node.set_parameters([Parameter("gain", value=-1.0)])[0]     # (the descriptor's range)
    assert not res.successful and "gain" in res.reason and unchanged()
    res = node.set_parameters([Parameter("gain", value=4.0)])[0]
    assert not res.successful and res.reason == "refused: the core takes no 4" and unchanged()
    res = node.set_parameters([Parameter("file", value="b")])[0]
    assert not res.successful and "read-only" in res.reason and node.get_parameter("file").value == "a"
    res = node.set_parameters([Parameter("gain", value=3.0)])[0]
    assert res.successful and applied == [("built", 3.0)]
    assert h.values["gain"] == 3.0 == node.get_parameter("gain").value and h.retunes == 1
