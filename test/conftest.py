"""Shared fixtures: the vehicle description, the repository's config directory, and for the
ROS tests a domain and a context of the test's own."""
import functools
import os
import re
import sys
import tempfile
from pathlib import Path

import pytest

# Every ROS participant a test creates stays on loopback (before rclpy is imported anywhere).
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
if "ROS_LOG_DIR" not in os.environ:
    # (removed again when the session ends: one folder per run would pile up in /tmp)
    _OWN_LOG_DIR = os.environ["ROS_LOG_DIR"] = tempfile.mkdtemp(prefix="vortex-test-ros-log-")
else:
    _OWN_LOG_DIR = None
os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE",
                      str(Path(__file__).resolve().parents[1] / "config" / "fastdds.xml"))
# The helpers here (rosutil.py, missionutil.py, worldchecks.py) and the test files others take
# from (test_faults.Injector, ...) importable from a test in any folder of test/ (pytest's
# default "prepend" import mode puts only a test file's own folder on the path).
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.extend(sorted({str(p.parent)
                        for p in Path(__file__).resolve().parent.glob("*/test_*.py")}))

from vortex_control.vehicle import load_vehicle

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle(REPO / "config" / "vehicle.yaml")


@pytest.fixture(scope="session")
def shipped_study():
    """``load_study`` of a file of config/studies/ by name, loaded once a session (the mission
    study generates and checks every one of its courses)."""
    from functools import cache

    from vortex_sim.study import load_study
    return cache(lambda name: load_study(REPO / "config" / "studies" / name))


@pytest.fixture
def ros(request, monkeypatch):
    """A :class:`rosutil.Ros` (context + executor) on a domain of this test's own."""
    from rosutil import Ros, domain_for
    domain = domain_for(request.node.nodeid)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    r = Ros(domain)
    r.domain = domain
    yield r
    r.close()


#: The system tests: files whose tests run the whole graph with vortex-sil (marked ``sil`` and
#: ``ros``; a new test in one of them is marked too). A SIL test elsewhere takes
#: ``@pytest.mark.sil`` itself.
SIL_FILES = {"test_sil.py", "test_sil_world.py", "test_supervisor_sil.py", "test_faults.py",
             "test_thruster_failures.py", "test_report.py", "test_sil_repeat.py"}
#: Pure tests that take seconds each (whole in-process missions and closed-loop runs, a Dask
#: cluster): marked ``slow``, left out of ``scripts/test --fast``.
SLOW_FILES = {"test_mission_loop.py", "test_study.py", "test_closed_loop.py",
              "test_cli_closed_loop.py"}


#: Under pytest-xdist (``scripts/test`` runs the suite in two workers, ``--dist loadgroup``) the
#: tests that share an expensive module or session fixture (a SIL run or a whole in-process run
#: checked by several tests, a study's courses) are one group each, so that the fixture is made
#: once, not once on each worker: {file: fixtures}, a group per fixture ("name[]": a group per
#: parameter of a parametrized fixture, by the test id's parameter; "a|b": the tests that take
#: a or b, one group named a). Every other test goes on its own to whichever worker is free. (A
#: whole file as one group put minutes of independent missions on one worker. The tests that
#: kill processes or check /dev/shm need no group of their own: a run's leak check counts only
#: its own processes' files, rosutil.ShmWatch.)
SHARED_FIXTURES = {
    "test_mission_loop.py": ("run[]", "obstacle"),
    "test_closed_loop.py": ("runs",),
    "test_supervisor_sil.py": ("full[]", "injected"),
    "test_sil_repeat.py": ("runs",),
    "test_report.py": ("bag",),
    "test_health_sil.py": ("leak", "stopped"),
    "test_store_sil.py": ("damaged",),
    "test_faults.py": ("faulted_run",),
    "test_sil.py": ("runs|run",),
    "test_sil_world.py": ("survey",),
    "test_thruster_failures.py": ("scenarios",),
}
#: ... and these tests of several files, one group each (group: {file: {test}})
SHARED_TESTS = {
    "shipped_study": {
        "test_mission_study.py": {"test_the_shipped_study_has_at_least_200_runs_of_every_combination"},
        "test_study.py": {"test_every_shipped_study_loads"}},
}


def _imports_rosutil(module) -> bool:
    """Whether a test module took anything from test/rosutil.py (domains, ROS processes)."""
    return any(getattr(v, "__module__", None) == "rosutil" or getattr(v, "__name__", None)
               == "rosutil" for v in vars(module).values())


@pytest.hookimpl(tryfirst=True)    # before xdist's, which reads the groups
def pytest_collection_modifyitems(config, items):
    """The markers of pytest.ini, by file and fixture: ``ros`` for a test that starts ROS
    participants (it takes the ``ros`` fixture, its file takes the ROS helpers of rosutil.py or
    has a test that takes the fixture), ``sil`` (and ``ros``) for the system tests of
    SIL_FILES, ``slow`` for SLOW_FILES and the SIL tests."""
    ros_files = {item.path.name for item in items if "ros" in item.fixturenames}
    ros_files |= {item.path.name for item in items
                  if item.module is not None and _imports_rosutil(item.module)}
    for item in items:
        name = item.path.name
        if name in SIL_FILES or item.get_closest_marker("sil"):
            item.add_marker(pytest.mark.sil)
            item.add_marker(pytest.mark.ros)
            item.add_marker(pytest.mark.slow)
        elif name in ros_files or "ros" in item.fixturenames:
            item.add_marker(pytest.mark.ros)
        if name in SLOW_FILES:
            item.add_marker(pytest.mark.slow)


@functools.cache
def _fixtures_of(path: Path) -> dict[str, set[str]]:
    """{test function name: the names its signature takes} of a test file, read from its text
    (the xdist controller sees node ids only)."""
    try:
        text = path.read_text()
    except OSError:
        return {}
    return {m.group(1): set(re.findall(r"\w+", m.group(2)))
            for m in re.finditer(r"^def (test_\w+)\(([^)]*)\)", text, re.M)}


def _fixture_group(path: Path, name: str, param: str) -> str | None:
    """The SHARED_FIXTURES group of test ``name`` (with parameter id ``param``) of ``path``:
    "<file>:<fixture>" or "<file>:<fixture>[<param>]", or None if it takes none of them."""
    takes = _fixtures_of(path).get(name, set())
    for fixture in SHARED_FIXTURES.get(path.name, ()):
        names = fixture.removesuffix("[]").split("|")
        if takes & set(names):
            group = f"{names[0]}[{param}]" if fixture.endswith("[]") else names[0]
            return f"{path.name}:{group}"
    return None


def xdist_group(nodeid: str) -> str | None:
    """The worker group of a test under ``--dist loadgroup``: "shared:<file>:<fixture>"
    (SHARED_FIXTURES) or "shared:<group>" (SHARED_TESTS), or None for a test that goes on its
    own to any worker."""
    file, _, name = nodeid.partition("::")
    path = REPO / file
    name, _, param = name.partition("[")
    param = param.removesuffix("]")
    group = _fixture_group(path, name, param)
    if group:
        return f"shared:{group}"
    return next((f"shared:{group}" for group, tests in SHARED_TESTS.items()
                 if name in tests.get(path.name, ())), None)


#: The groups and tests that take longest (about 40-70 s of wall time each), in the order the
#: workers start them (then the other system tests, then the rest by number of tests): a long
#: one started last leaves the other worker idle at the end. (``scripts/test --durations=60``
#: shows the tests that take longest.)
FIRST_GROUPS = ("shared:test_supervisor_sil.py:injected",
                "shared:test_sil_repeat.py:runs",
                "shared:test_supervisor_sil.py:full[realistic_a_tails]",
                "shared:test_store_sil.py:damaged",
                "shared:test_health_sil.py:stopped",
                "shared:test_closed_loop.py:runs")


@pytest.hookimpl(optionalhook=True)      # (without xdist: never called)
def pytest_xdist_make_scheduler(config, log):
    """``--dist loadgroup`` with the groups of :func:`xdist_group` (xdist's own xdist_group
    markers do not reach its scheduler under pytest 9)."""
    if config.getvalue("dist") != "loadgroup":
        return None
    from xdist.scheduler import LoadScopeScheduling

    class Groups(LoadScopeScheduling):
        def _split_scope(self, nodeid: str) -> str:
            return xdist_group(nodeid) or nodeid

        def _assign_work_unit(self, node) -> None:
            # the next group: the first of FIRST_GROUPS still waiting, else one of the system
            # tests (a SIL run each), else the one of most tests (xdist's order)
            first = next((g for g in FIRST_GROUPS if g in self.workqueue), None)
            if first is None:
                first = max(self.workqueue, key=lambda g: (
                    any(Path(t.partition("::")[0]).name in SIL_FILES for t in self.workqueue[g]),
                    len(self.workqueue[g])))
            self.workqueue.move_to_end(first, last=False)
            super()._assign_work_unit(node)
    return Groups(config, log)


#: One ROS test run at a time on a machine: the ROS tests choose their domains by name
#: (test/rosutil.py), so two runs at once (two checkouts, or `scripts/test` twice) would hear
#: each other's nodes and take each other's vortex-sil domain locks. A second run waits here.
#: Only a selection with ROS tests takes it: pure tests share nothing between runs.
#: (/tmp, not $TMPDIR: every run on the machine must find the same file.)
SUITE_LOCK = Path("/tmp/vortex-autonomy-tests.lock")


def acquire_suite_lock():
    """Take the suite lock (waiting, and saying so, while another run holds it); returns the
    open file that holds it until the process exits, or None without a writable /tmp."""
    import fcntl
    try:
        f = open(SUITE_LOCK, "a+")
    except OSError:                     # no writable /tmp: nothing to serialise against
        return None
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        holder = f.read().strip() or "?"
        print(f"another test run (PID {holder}) holds {SUITE_LOCK}: its ROS tests use the same "
              "domains; waiting for it to finish", file=sys.stderr, flush=True)
        fcntl.flock(f, fcntl.LOCK_EX)
    f.seek(0)
    f.truncate()
    f.write(f"{os.getpid()}\n")
    f.flush()
    return f


def pytest_configure(config):
    if hasattr(config, "workerinput"):
        # each xdist worker and its processes get a temporary folder of their own: tests check
        # that a run left no vortex-sil folder in theirs, and the other worker's runs use one
        own = Path(tempfile.gettempdir()) / f"vortex-tests-{os.getppid()}-{config.workerinput['workerid']}"
        own.mkdir(exist_ok=True)
        os.environ["TMPDIR"] = tempfile.tempdir = str(own)
    # pytest-xdist: the controller holds the lock for its workers (they run its selection,
    # which it does not see before they collect): a parallel run is a ROS run unless its
    # marker expression leaves ros out
    if (getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput")
            and not config.option.collectonly
            and "not ros" not in (config.option.markexpr or "")):
        config._vortex_suite_lock = acquire_suite_lock()


def pytest_collection_finish(session):
    """A run (not an xdist worker: its controller holds the lock) whose selection has ROS or
    SIL tests takes the suite lock before the first test."""
    config = session.config
    if (hasattr(config, "workerinput") or hasattr(config, "_vortex_suite_lock")
            or config.option.collectonly):
        return
    if any(item.get_closest_marker("ros") for item in session.items):
        config._vortex_suite_lock = acquire_suite_lock()


def pytest_sessionfinish(session, exitstatus):
    """Whatever DDS left in /dev/shm (processes killed on purpose by the tests) goes, and the
    run's ROS log folder when every test passed."""
    from vortex_sim.sil import remove_unused_shm
    remove_unused_shm()
    own = Path(tempfile.gettempdir())
    if hasattr(session.config, "workerinput") and exitstatus == 0 \
            and own.name.startswith("vortex-tests-"):
        import shutil
        shutil.rmtree(own, ignore_errors=True)   # the worker's own (pytest_configure)
    if _OWN_LOG_DIR is not None:
        if exitstatus == 0:
            import shutil
            shutil.rmtree(_OWN_LOG_DIR, ignore_errors=True)
        else:                            # kept for whoever looks into the failure
            print(f"\nROS logs of this run: {_OWN_LOG_DIR}", file=sys.stderr)
