"""Harness of the ROS tests of the graph: a context and a domain of the test's own, spinning
until a condition holds, the processes a test leaves, and /dev/shm files it leaves."""
from __future__ import annotations

import os
import threading
import time
import zlib
from pathlib import Path
from typing import Callable

import rclpy
from rclpy.signals import SignalHandlerOptions

from vortex_msgs_py.operator import SIL_OPERATOR
from vortex_msgs_py.runtime import make_executor
from vortex_sim.sil import shm_held_by, shm_in_use

#: Parameter overrides of a node built in a test without an operator: released and AUTONOMOUS
#: from the start, as vortex-sil sets them (the nodes' defaults are the robot's safe start).
def released():
    from rclpy.parameter import Parameter
    return [Parameter(k, value=v) for k, v in SIL_OPERATOR.items()]


#: Domains of these tests (test_recorder/test_replay use 150..229).
DOMAINS = range(101, 150)   # (vortex-sil takes free domains from 1..100)


def worker_share(domains: range) -> range:
    """The part of ``domains`` of this pytest-xdist worker (all of it without xdist): tests
    of two workers run at once, and two tests on one domain would hear each other."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    n = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    if not worker.startswith("gw") or n <= 1:
        return domains
    i, size = int(worker[2:]), len(domains) // n
    return domains[i * size:(i + 1) * size]


def domain_for(nodeid: str, domains: range = DOMAINS) -> int:
    """The domain of the test ``nodeid``: the same in every run (of this worker's share)."""
    share = worker_share(domains)
    return share[zlib.crc32(nodeid.encode()) % len(share)]


class Ros:
    """A context on the test's domain, an executor, and helpers to spin it."""

    def __init__(self, domain: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.executor = make_executor(context=self.context)
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, cond: Callable[[], bool], timeout: float = 10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return cond()

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        for n in self.nodes:
            n.destroy_node()
        self.context.try_shutdown()


#: Helpers of this test process that outlive a test but are no ROS participants: Python's
#: multiprocessing resource tracker (started by the first process pool, with the environment
#: of that moment, so it may carry a test's ROS_DOMAIN_ID for the rest of the session).
#: The pytest-xdist controller and workers of this run carry the ROS_DOMAIN_ID scripts/test set,
#: which may be a test's.
#: A test's own helper process says "vortex-test-helper" in its command line.
NOT_ROS = ("multiprocessing.resource_tracker", "-m pytest", "exec(eval(sys.stdin.readline()))",
           "vortex-test-helper")


def processes_in_domain(domain: int) -> list[tuple[int, str]]:
    """(pid, command) of every process but this one (and its helpers in :data:`NOT_ROS`) whose
    environment has ROS_DOMAIN_ID=domain."""
    me = os.getpid()
    out = []
    want = f"ROS_DOMAIN_ID={domain}".encode()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == me:
            continue
        try:
            env = (d / "environ").read_bytes().split(b"\0")
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if want in env and not any(h in cmd for h in NOT_ROS):
            out.append((int(d.name), cmd))
    return out


def shm_files() -> set[str]:
    """Fast DDS files in /dev/shm."""
    try:
        return {p.name for p in Path("/dev/shm").iterdir() if "fastrtps" in p.name}
    except OSError:
        return set()


def _mapped_shm() -> set[str]:
    """Names of /dev/shm files some live process has mapped or open."""
    return shm_in_use()


class ShmWatch:
    """The Fast DDS files in /dev/shm that the processes of ROS domain ``domain`` hold, sampled
    every ``period`` seconds from construction until :meth:`leaked`: what a run there can leave.

    Only files one of the run's own processes held count. A test beside this one (the other
    xdist worker) that SIGKILLs its nodes orphans files that look just like a leak; they were
    never this run's. (This process is not watched: its participants are the test's own.)"""

    #: A watch whose test never asked (it failed first) stops by itself after this long [s].
    MAX_S = 900.0

    def __init__(self, domain: int, period: float = 0.25) -> None:
        self.domain = domain
        self.held: set[str] = set()
        self.samples = 0           # how many times it has looked
        self._period = period
        self._end = time.monotonic() + self.MAX_S
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name=f"shm-watch-{domain}",
                                        daemon=True)
        self._thread.start()

    def _sample(self) -> None:
        for pid, _cmd in processes_in_domain(self.domain):
            self.held |= {n for n in shm_held_by(pid) if "fastrtps" in n}
        self.samples += 1

    def _watch(self) -> None:
        while time.monotonic() < self._end:
            self._sample()
            if self._stop.wait(self._period):
                return

    def leaked(self, wait: float = 2.0) -> set[str]:
        """Stop watching; the files the run's processes held that are still there and that no
        live process holds. Files still held are given ``wait`` seconds to go.

        (Semaphores are neither mapped nor open; ``fastrtps_port<N>`` are the SHM transport's
        port segments, which Fast DDS leaves by design and reclaims in the next participant on
        that port.)"""
        self._stop.set()
        self._thread.join()
        self._sample()
        end = time.monotonic() + wait
        while True:
            left = shm_files() & self.held
            leaked = {n for n in left if n not in _mapped_shm()
                      and not n.startswith(("sem.", "fastrtps_port"))}
            if not left or time.monotonic() > end:
                return leaked
            if not leaked and not (left - _mapped_shm()):
                return set()
            time.sleep(0.2)
