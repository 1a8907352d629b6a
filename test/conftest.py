"""Shared fixtures: the vehicle description, the repository's config directory, and for the
ROS tests a domain and a context of the test's own."""
import os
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
sys.path.insert(0, str(Path(__file__).resolve().parent))

from vortex_control.vehicle import load_vehicle

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle(REPO / "config" / "vehicle.yaml")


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


#: One test run at a time on a machine: the ROS tests choose their domains by name
#: (test/rosutil.py), so two runs at once (two checkouts, or `scripts/test` twice) would hear
#: each other's nodes and take each other's vortex-sil domain locks. A second run waits here.
#: (/tmp, not $TMPDIR: every run on the machine must find the same file.)
SUITE_LOCK = Path("/tmp/vortex-autonomy-tests.lock")


def pytest_configure(config):
    import fcntl
    try:
        f = open(SUITE_LOCK, "a+")
    except OSError:                     # no writable /tmp: nothing to serialise against
        return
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
    config._vortex_suite_lock = f       # held until the process exits


def pytest_sessionfinish(session, exitstatus):
    """Whatever DDS left in /dev/shm (processes killed on purpose by the tests) goes, and the
    run's ROS log folder when every test passed."""
    from vortex_sim.sil import remove_unused_shm
    remove_unused_shm()
    if _OWN_LOG_DIR is not None:
        if exitstatus == 0:
            import shutil
            shutil.rmtree(_OWN_LOG_DIR, ignore_errors=True)
        else:                            # kept for whoever looks into the failure
            print(f"\nROS logs of this run: {_OWN_LOG_DIR}", file=sys.stderr)
