"""Shared fixtures: the vehicle description, the repository's config directory, and for the
ROS tests a domain and a context of the test's own."""
import os
import sys
import tempfile
from pathlib import Path

import pytest

# Every ROS participant a test creates stays on loopback (before rclpy is imported anywhere).
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="vortex-test-ros-log-"))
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


def pytest_sessionfinish(session, exitstatus):
    """Whatever DDS left in /dev/shm (processes killed on purpose by the tests) goes."""
    from vortex_sim.sil import remove_unused_shm
    remove_unused_shm()
