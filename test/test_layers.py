"""The packages' layers, read from the source: the robot's packages never import the simulator
or its tools, no module imports itself round a circle, and the robot's install leaves the
SIL's libraries out."""
import ast
import functools
import re

from conftest import REPO

#: What runs on the robot, bottom layer first; vortex_sim (the plant, the SIL and the tools)
#: sits on top and may import them all.
ROBOT = ("vortex_common", "vortex_msgs_py", "vortex_control", "vortex_guidance",
         "vortex_supervisor")
SIL = ("vortex_sim",)
#: Libraries of the SIL and its tools (setup.py's "sil" extra), not of the robot.
SIL_LIBRARIES = {"matplotlib", "dask", "distributed", "tqdm", "foxglove"}
#: Robot modules that import a SIL library behind an optional switch (vortex-path --png).
OPTIONAL = {("vortex_guidance.cli", "matplotlib")}


@functools.lru_cache(maxsize=1)
def module_imports() -> dict[str, frozenset[str]]:
    """module -> every name it imports (at any depth, TYPE_CHECKING too), relative imports
    resolved to absolute names."""
    out: dict[str, set[str]] = {}
    for pkg in ROBOT + SIL:
        for f in (REPO / pkg).glob("*.py"):
            mod = f"{pkg}.{f.stem}" if f.stem != "__init__" else pkg
            names: set[str] = set()
            for node in ast.walk(ast.parse(f.read_text(), str(f))):
                if isinstance(node, ast.Import):
                    names.update(a.name for a in node.names)
                elif isinstance(node, ast.ImportFrom):
                    base = node.module or ""
                    if node.level:
                        base = pkg + ("." + base if base else "")
                    names.add(base)
                    names.update(f"{base}.{a.name}" for a in node.names)
            out[mod] = frozenset(names)
    return out


def module_graph() -> dict[str, set[str]]:
    """module -> the modules of this repository it imports."""
    imports = module_imports()
    return {m: {n for n in names if n in imports and n != m} for m, names in imports.items()}


def test_robot_packages_never_import_the_simulator_or_its_tools():
    bad = sorted((m, n) for m, names in module_imports().items() if m.split(".")[0] in ROBOT
                 for n in names if n.split(".")[0] in SIL)
    assert not bad, f"robot modules importing vortex_sim: {bad}"
    assert len([m for m in module_imports() if m.split(".")[0] in ROBOT]) > 40


def test_each_layer_imports_only_the_layers_below():
    # vortex_common knows no other package; the adapter only vortex_common; control, guidance
    # and the supervisor in that order (guidance follows the controller's reference type, the
    # planner builds the guidance's paths)
    below = {"vortex_common": set(), "vortex_msgs_py": {"vortex_common"},
             "vortex_control": {"vortex_common", "vortex_msgs_py"},
             "vortex_guidance": {"vortex_common", "vortex_msgs_py", "vortex_control"},
             "vortex_supervisor": {"vortex_common", "vortex_msgs_py", "vortex_control",
                                   "vortex_guidance"}}
    for m, names in module_imports().items():
        top = m.split(".")[0]
        if top in below:
            ours = {n.split(".")[0] for n in names} & set(ROBOT + SIL)
            assert ours <= below[top] | {top}, (m, sorted(ours))


def test_robot_modules_import_no_sil_library():
    bad = sorted((m, n.split(".")[0]) for m, names in module_imports().items()
                 if m.split(".")[0] in ROBOT for n in names
                 if n.split(".")[0] in SIL_LIBRARIES and (m, n.split(".")[0]) not in OPTIONAL)
    assert not bad, bad


def test_no_import_circles():
    graph = module_graph()
    # Tarjan's strongly connected components: any with more than one module is a circle
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"
    assert sum(map(len, graph.values())) > 100     # the graph was read


def _setup_lists() -> tuple[list[str], dict[str, list[str]]]:
    tree = ast.parse((REPO / "setup.py").read_text())
    values = {t.id: ast.literal_eval(n.value) for n in tree.body if isinstance(n, ast.Assign)
              for t in n.targets if isinstance(t, ast.Name) and t.id in ("ROBOT_REQUIRES", "EXTRAS")}
    return values["ROBOT_REQUIRES"], values["EXTRAS"]


def test_the_robot_install_has_no_sil_library_and_every_requirement_is_pinned():
    robot, extras = _setup_lists()
    pypi_of = {"foxglove": "foxglove-sdk"}
    sil_dists = {pypi_of.get(m, m).lower() for m in SIL_LIBRARIES}
    assert not {r.lower() for r in robot} & sil_dists
    assert sil_dists <= {r.lower() for r in extras["sil"]}
    pinned = {line.split("==")[0].split("[")[0].strip().lower()
              for line in (REPO / "requirements.txt").read_text().splitlines()
              if "==" in line and not line.lstrip().startswith("#")}
    for name in [*robot, *(r for rs in extras.values() for r in rs)]:
        assert name.lower() in pinned, f"{name}: not pinned in requirements.txt"


def definitions(pattern: str) -> list[str]:
    """The files of the packages with a line matching ``pattern``, one entry per line."""
    rx = re.compile(pattern, re.M)
    return sorted(str(p.relative_to(REPO)) for pkg in ROBOT + SIL for p in (REPO / pkg).glob("*.py")
                  for _ in rx.finditer(p.read_text()))


#: Each thing defined once: a pattern of its definition -> the one file that has it.
SINGLE = {
    # R(Theta) (4.4) is written out in one function; R(psi) (3.3a), T_Theta (4.5), J (4.3),
    # g(eta)
    r"^def (_rotation_entries|rotation_z|rot_z|angular_transform|J|restoring_terms)\(":
        ["vortex_common/model.py"] * 5,
    # the angle wrap (and the branch nearest a reference): a modulo of 2 pi, the angle of a
    # complex exponential, an atan2 of a sine and a cosine
    r"% \(?(2(\.0)? \* (math|np)\.pi|_TWO_PI)|np\.angle\(np\.exp|atan2\((math|np)\.sin":
        ["vortex_common/angles.py"] * 3,
    # the control modes and mode requests: their strings appear once
    r"[\"'](MANEUVER|DP|RISK_DP|EVADE)[\"']": ["vortex_common/control_modes.py"] * 4,
}


def test_each_thing_is_defined_once():
    for pattern, files in SINGLE.items():
        assert definitions(pattern) == files, pattern


CAMERA_NAMES = r"(?<![.\w])(front_range_m|front_half_angle(_deg)?|bottom_radius_m|camera_rate_hz|rate_hz)"


def test_the_camera_zones_are_config_vehicle_yaml_s():
    # no module writes a zone's number (a dataclass default, a parameter's default) ...
    assert definitions(CAMERA_NAMES + r"\b[\"']?\s*(:\s*float\s*)?[=:,]\s*(math\.radians\()?[0-9]") == []
    # ... and of the configuration files only vehicle.yaml gives them
    rx = re.compile(r"^\s*" + CAMERA_NAMES + r":\s*[0-9]", re.M)
    files = sorted(str(p.relative_to(REPO)) for p in (REPO / "config").glob("*.yaml")
                   for _ in rx.finditer(p.read_text()))
    assert files == ["config/vehicle.yaml"] * 4
