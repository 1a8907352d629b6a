"""vortex-sil: run the whole graph on a scenario (software in the loop), record it, summarise it.

Default: every node of :data:`vortex_msgs_py.graph.NODES` in its own process (as deployed), the
simulator in lockstep sim time (deterministic, as fast as the hops allow). ``--composed`` runs
the same node classes in this process on one executor; ``--real-time`` paces the simulator to
the wall clock. The run stops at the end of the scenario, on Ctrl-C or SIGHUP, or when a node
dies (exit code 1, naming it); the bag is finalised in every case but a SIGKILL of the
recorder. A run whose bag lacks messages the graph published, or whose lockstep steps were not
all answered, exits with 4 and says what is missing, without metrics. The nodes die with
vortex-sil (parent-death signal, and a parent watch in the node runtime).
"""
from __future__ import annotations

import ctypes
import errno
import fcntl
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

import yaml

from vortex_common.cliutil import ArgumentParser, run_cli
from vortex_common.config import config_path, load_yaml, ros_parameters
from vortex_msgs_py import contract as C
from vortex_msgs_py.graph import NODES, ROUTE, SUPERVISOR, NodeSpec
from vortex_msgs_py.operator import SIL_OPERATOR
from vortex_msgs_py.runtime import PARENT_PID_VAR, StopFlag

from .attach import sil_class, write_stats
from .lockstep import round_period_ns
from .perception import PerceptionSettings
from .scenario import Scenario, load_scenario, node_parameters
from .sil_summary import (PROG, SilResult, approaches_json, blame_stall, format_summary,
                          run_problems, unmeant_contacts)

#: Exit codes: 0 done, 1 a node failed, 2 bad input, 4 the run is incomplete (messages not
#: recorded, steps not answered), 5 the mission failed, 6 a collision, 130 interrupted.
EXIT_NODE_FAILED = 1
EXIT_INCOMPLETE = 4
EXIT_INTERRUPTED = 130
#: Environment variable of a run's ROS namespace, from run_sil to the nodes it starts ("/": root).
NAMESPACE_VAR = "VORTEX_NAMESPACE"
#: Wall time a node gets to exit after SIGINT before it is killed [s].
STOP_TIMEOUT_S = 10.0
#: Nodes off the control chain run at a lower CPU priority (nice), so that on two cores the
#: chain sim -> guidance -> controller -> allocator gets the CPU first; the recorder's deep
#: queues (contract.STREAM_DEPTH) absorb its lag and it catches up when the chain waits.
BACKGROUND_NICE = {"recorder": 10, "waypoint_source": 5, "path_generator": 5}
#: Nodes started again when they die during a run (the robot launch file respawns them too).
RESPAWN = frozenset(SUPERVISOR)
#: How often each of them is started again at most in one run.
RESPAWN_LIMIT = 5
#: Exit code when the mission ended in MissionFailed or did not end within the run.
EXIT_MISSION_FAILED = 5
#: Exit code when the hull touched an object or obstacle it was not meant to (all but the buoy
#: of a TouchBuoys task), in a run that was otherwise a success.
EXIT_COLLISION = 6
#: ROS domains vortex-sil picks from when ROS_DOMAIN_ID is not set (locked per run).
DOMAIN_RANGE = range(1, 101)
#: Domains Fast DDS can use with its default ports (ROS_DOMAIN_ID given by the user).
DOMAIN_LIMIT = 232

#: prctl(2) of the C library, looked up before any fork (the child only calls it).
PR_SET_PDEATHSIG = 1
try:
    _prctl = ctypes.CDLL(None, use_errno=True).prctl if sys.platform.startswith("linux") else None
except (OSError, AttributeError):       # pragma: no cover - not Linux
    _prctl = None


# ----------------------------------------------------------------------------- environment
class DomainError(ValueError):
    """The ROS domain of a run is taken or unusable; the message says which and what to do."""


def _lock_path(domain: int) -> Path:
    # /tmp, not $TMPDIR: every run on the machine must find the same file (a run with a
    # TMPDIR of its own would take domains others hold)
    base = Path("/tmp")
    if not os.access(base, os.W_OK):
        base = Path(tempfile.gettempdir())
    return base / f"vortex-sil-domain-{domain}.lock"


class DomainLock:
    """A ROS_DOMAIN_ID no other vortex-sil on this machine uses while this one runs: an flock on
    /tmp/vortex-sil-domain-<id>.lock (holding the owner's PID), taken whatever chose the domain.
    Without ROS_DOMAIN_ID the first free one of 1..100 is taken; a ROS_DOMAIN_ID that another
    run holds is refused (DomainError), as two runs on one domain hear each other."""

    def __init__(self) -> None:
        self.fd: int | None = None
        env = os.environ.get("ROS_DOMAIN_ID", "").strip()
        if env:
            if not env.isdigit() or int(env) > DOMAIN_LIMIT:
                raise DomainError(f"ROS_DOMAIN_ID: '{env}' is not a domain id (0..{DOMAIN_LIMIT})")
            d = int(env)
            if not self._try(d):
                raise DomainError(f"ROS_DOMAIN_ID={d} is in use by another vortex-sil run "
                                  f"({self._holder(d)}); two runs on one domain hear each "
                                  "other. Unset ROS_DOMAIN_ID to let vortex-sil choose a free "
                                  "one, or choose another")
            return
        start = os.getpid() % len(DOMAIN_RANGE)
        for i in range(len(DOMAIN_RANGE)):
            if self._try(DOMAIN_RANGE[(start + i) % len(DOMAIN_RANGE)]):
                return
        raise DomainError(f"no free ROS domain id: {DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1} "
                          "are all locked by other vortex-sil runs")

    def _try(self, d: int) -> bool:
        fd = os.open(_lock_path(d), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES):
                return False
            raise
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd, self.domain = fd, d
        return True

    @staticmethod
    def _holder(d: int) -> str:
        try:
            pid = _lock_path(d).read_text().split()[0]
            return f"pid {pid}, lock {_lock_path(d)}"
        except (OSError, IndexError):
            return f"lock {_lock_path(d)}"

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def ros_environment(domain: int, run_dir: Path) -> dict[str, str]:
    """The environment of the graph: loopback discovery and the run's own domain unless the
    user set them, the fast-discovery profile of config/fastdds.xml, logs and stats in the run
    directory unless ROS_LOG_DIR is set."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if "FASTRTPS_DEFAULT_PROFILES_FILE" not in env:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(config_path("fastdds.xml"))
    env["ROS_DOMAIN_ID"] = str(domain)
    env.setdefault("ROS_LOG_DIR", str(run_dir / "ros_log"))
    env["VORTEX_STATS_DIR"] = str(run_dir / "stats")
    env["PYTHONUNBUFFERED"] = "1"
    env[PARENT_PID_VAR] = str(os.getpid())       # the nodes stop when this process is gone
    return env


# ----------------------------------------------------------------------------- parameters
def graph_nodes(record: bool, world: bool = False, mission: bool = False) -> list[NodeSpec]:
    """The nodes of a SIL run: not the vehicle-only ones; the recorder only when recording, the
    perception emulator only when the scenario has a world, and either the supervisor (a
    mission) or the waypoint source standing in for it (a fixed route)."""
    left_out = set(ROUTE if mission else SUPERVISOR)
    return [n for n in NODES if n.sil and (record or n.name != "recorder")
            and (world or n.name != "perception") and n.name not in left_out]


class _NoAliases(yaml.SafeDumper):
    """A SafeDumper that writes a value seen twice twice, not as an alias."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def sil_parameters(scenario: Scenario, *, real_time: bool, duration: float | None,
                   bag: Path | None, topics: Sequence[str] | None,
                   nodes: Sequence[NodeSpec], composed: bool = False,
                   run_dir: Path | None = None, namespace: str = "/",
                   outside: Sequence[str] = ()) -> dict[str, Any]:
    """The ROS 2 params-file mapping of a run: config/nodes.yaml (the nodes' run-time
    parameters), the scenario's tuning (config/tuning.yaml with the scenario's overrides), sim
    time everywhere but in the simulator, and the scenario for the simulator and the waypoint
    source. Composed, only the recorder's subscriptions go over DDS (the others are served by
    the process's LocalBus), so only they are waited for."""
    names = {n.name for n in nodes}
    dds_readers = names & {"recorder"} if composed else names
    tuning = node_parameters(scenario.tuning)
    base = load_yaml(config_path("nodes.yaml"))
    out: dict[str, Any] = {}
    for n in nodes:
        # Composed, the nodes' clocks follow /clock through the process's LocalBus (see
        # run_composed), not through rclpy's own /clock subscription over DDS.
        sim_time = n.name != "simulator" and not (composed and n.name != "recorder")
        params: dict[str, Any] = {"use_sim_time": sim_time}
        declared = {p.name for p in getattr(n.node_class(), "PARAMS", ())}
        params.update(ros_parameters(base, n.name, "nodes.yaml", declared=declared))
        params.update(tuning.get(n.name, {}))
        out[n.name] = {"ros__parameters": params}
    # The lockstep handshake (every message, matched by stamp) is the SIL's; in real time the
    # chain runs as on the robot.
    pairing = "newest" if real_time else "exact"
    for n in nodes:
        if any(p.name == "pairing" for p in getattr(n.node_class(), "PARAMS", ())):
            out[n.name]["ros__parameters"]["pairing"] = pairing
    # SIL has no operator: the nodes start released and AUTONOMOUS (the robot's nodes.yaml
    # starts them killed and in MANUAL), the mission without a countdown
    for n in nodes:
        params = out[n.name]["ros__parameters"]
        declared = {p.name for p in getattr(n.node_class(), "PARAMS", ())}
        params.update({k: v for k, v in SIL_OPERATOR.items() if k in declared})
    recorded = list(topics) if topics else None
    if "recorder" in names and not topics and "perception" not in names:
        # no world: the perception emulator's topics would stay empty; leaving them out keeps
        # the recorder's discovery as small as the graph
        recorded = [t for t in out["recorder"]["ros__parameters"].get(
            "topics", [t.name for t in C.TOPICS]) if C.topic(t).publisher != "perception"]
    sim = out["simulator"]["ros__parameters"]
    expected = C.expected_subscribers(dds_readers, recorded)
    participants = lockstep_participants(nodes, real_time, outside)
    if participants:
        # the supervisor and the perception emulator in lockstep (vortex_sim.lockstep)
        periods = [1.0 / (scenario.perception.camera_rate_hz if scenario.perception is not None
                          else PerceptionSettings().camera_rate_hz)]
        if "mission_manager" in names:
            periods.append(float(out["mission_manager"]["ros__parameters"].get(
                "tick_period_s", 0.1)))
        step_ns = int(round(scenario.tuning.dt * 1e9))
        sim.update(lockstep_round_s=round_period_ns(step_ns, periods) / 1e9,
                   lockstep_participants=",".join(participants))
        tick_readers = [n for n in C.LOCKSTEP_TICK.subscribers
                        if n in dds_readers and n in participants]
        if tick_readers:
            expected[C.LOCKSTEP_TICK.name] = len(tick_readers)
    sim.update(scenario_file=scenario.source, step_s=scenario.tuning.dt, real_time=real_time,
               wait_for_subscribers=C.format_expected(expected), progress=True)
    if duration is not None:
        sim["duration_s"] = float(duration)
    if "waypoint_source" in names:
        out["waypoint_source"]["ros__parameters"]["scenario_file"] = scenario.source
    if "mission_manager" in names:
        mm = out["mission_manager"]["ros__parameters"]
        mm.update(mission_file=scenario.mission.source,
                  start_delay_s=float(scenario.mission_start_delay))
        if scenario.perception is not None:
            z = scenario.perception.zones
            mm.update(front_range_m=float(z.front_range_m),
                      front_half_angle_deg=float(z.front_half_angle_deg),
                      bottom_radius_m=float(z.bottom_radius_m),
                      camera_rate_hz=float(scenario.perception.camera_rate_hz))
        if scenario.world is not None:
            # the basin as the world model's operating area (vortex_sim.mission_loop does too)
            mm["operating_area_m"] = "; ".join(f"{float(x)!r},{float(y)!r}"
                                               for x, y in scenario.world.basin.outline)
        if run_dir is not None:
            mm["objective_file"] = str(run_dir / "objective.json")
    out["guidance"]["ros__parameters"]["control_period_s"] = scenario.tuning.dt
    if "perception" in names and scenario.world is not None:
        per = out["perception"]["ros__parameters"]
        per["world_file"] = scenario.world.source
        per["scenario_file"] = scenario.source      # its world, with its own obstacles
        if scenario.perception is not None:
            per.update(scenario.perception.as_parameters())
    for n in nodes:
        overrides = sil_qos_overrides(n, namespace)
        if overrides:
            out[n.name]["ros__parameters"]["qos_overrides"] = overrides
    if "recorder" in names:
        # lockstep waits for a recorder that falls behind (starved of CPU by other work on the
        # machine) rather than overflow the queues towards it
        sim["recorder_lag_s"] = C.RECORDER_LAG_S
        rec = out["recorder"]["ros__parameters"]
        rec["output"] = str(bag)
        if recorded is not None:
            rec["topics"] = recorded
    return out


def lockstep_participants(nodes: Sequence[NodeSpec], real_time: bool,
                          outside: Sequence[str] = ()) -> list[str]:
    """The nodes that take part in the lockstep rounds (vortex_sim.lockstep): in lockstep
    only, and only in a mission's graph (the supervisor and the perception emulator run
    there); none otherwise. ``outside``: nodes left out (they run on sim time as on the robot,
    so that one can be stopped without stopping the simulation; the run does not repeat)."""
    names = [n.name for n in nodes]
    if real_time or "mission_manager" not in names:
        return []
    return [n for n in names if n in C.LOCKSTEP_PARTICIPANTS and n not in outside]


def lockstep_round_ns(params: dict[str, Any]) -> int:
    """The round period :func:`sil_parameters` gave the simulator [ns]; 0 without rounds."""
    return int(round(params["simulator"]["ros__parameters"].get("lockstep_round_s", 0.0) * 1e9))


def sil_qos_overrides(spec: NodeSpec, namespace: str = "/") -> dict[str, Any]:
    """The QoS overrides that make a vehicle node's sensor-like inputs (best effort on the
    robot, so that they hear best-effort publishers) reliable and deep in SIL, where a lost
    perception frame would change the run: ``{full topic name: {"subscription":
    {"reliability": "reliable", "depth": STREAM_DEPTH}}}`` for every stream the node subscribes
    to. Not for the control chain (its ``pairing: exact`` already takes every message reliably),
    the recorder (always reliable) or the simulation's own nodes."""
    chain = any(p.name == "pairing" for p in getattr(spec.node_class(), "PARAMS", ()))
    if chain or not spec.robot or spec.name == "recorder":
        return {}
    return {t.resolve(namespace): {"subscription": {"reliability": "reliable",
                                                     "depth": C.STREAM_DEPTH}}
            for t in C.TOPICS if spec.name in t.subscribers and not t.is_state
            and t is not C.CLOCK}


def params_file_sections(params: dict[str, Any]) -> dict[str, Any]:
    """:func:`sil_parameters` (by node name) as a params file whose sections apply under any
    namespace (``/**/guidance``: a plain ``guidance`` key is rcl's ``/guidance``, the root
    namespace only)."""
    return {f"/**/{name}": section for name, section in params.items()}


def check_parameters(params: dict[str, Any], nodes: Sequence[NodeSpec], source: str) -> None:
    """Check the generated parameters against each node's declared parameters (names, types,
    ranges) before anything starts, so that a scenario's tuning override a node would refuse
    is one line naming the scenario, the node and the parameter."""
    for spec in nodes:
        table = {p.name: p for p in getattr(spec.node_class(), "PARAMS", ())}
        for key, value in params[spec.name]["ros__parameters"].items():
            if key in ("use_sim_time", "qos_overrides"):
                continue
            if key not in table:
                raise ValueError(f"{source}: {spec.name}: unknown parameter '{key}'")
            try:
                table[key].check(value)
            except ValueError as exc:
                raise ValueError(f"{source}: {spec.name}.{exc}") from None


def check_faults(scenario: Scenario, vehicle_file: str) -> None:
    """The scenario's thruster faults against the simulated vehicle's thrusters (a ConfigError
    naming the entry), before anything starts."""
    from vortex_control.vehicle import load_vehicle

    from .faults import FaultSchedule
    FaultSchedule(scenario.thruster_faults, load_vehicle(vehicle_file).thrusters.count,
                  scenario.source)


# ----------------------------------------------------------------------------- processes
def node_command(spec: NodeSpec, round_ns: int = 0) -> list[str]:
    """The command of a node's process: ``python -m vortex_sim.attach <executable>``, the node
    of that console script with the SIL's bookkeeping attached (its stats file); with
    ``round_ns`` (a lockstep participant) ``... <executable> <round_ns>``, with the rounds
    attached too."""
    return [sys.executable, "-m", "vortex_sim.attach", spec.executable,
            *([str(round_ns)] if round_ns else [])]


def _tail(path: Path, lines: int = 8) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def _state(pid: int) -> str:
    """The state letter of a process (R, S, T stopped, Z, ...), '' if it is gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return ""


def run_processes(nodes: Sequence[NodeSpec], params_file: Path, env: dict[str, str],
                  run_dir: Path, stop: StopFlag, stopped: set[str] | None = None,
                  rounds: dict[str, int] | None = None
                  ) -> tuple[int, str | None, str, list[str], list[str]]:
    """Start every node as a process, wait for the simulator to finish, stop the rest.

    A supervisor node that dies is started again (as a launch file's ``respawn``, at most
    :data:`RESPAWN_LIMIT` times each; the mission manager resumes from its objective store);
    any other node that dies stops the run.

    Returns (exit code, failed node, reason, killed nodes, respawns as "node (exit code)");
    ``stopped`` gets the nodes found stopped (SIGSTOP, state T) when the run ended; ``rounds``
    maps the lockstep participants to the round period [ns] (:func:`node_command`).
    """
    stopped = set() if stopped is None else stopped
    rounds = rounds or {}
    logs = run_dir / "logs"
    procs: dict[str, subprocess.Popen] = {}
    specs = {spec.name: spec for spec in nodes}
    respawned: list[str] = []                 # "node (exit code N)", in order
    code, failed, reason = 0, None, ""
    try:
        for spec in nodes:
            procs[spec.name] = start_node(spec, params_file, env, logs,
                                          round_ns=rounds.get(spec.name, 0))
        while True:
            if stop.set:
                code, reason = EXIT_INTERRUPTED, "interrupted"
                break
            sim = procs["simulator"].poll()
            dead = [(n, p.returncode) for n, p in procs.items()
                    if n != "simulator" and p.poll() is not None]
            for n, rc in list(dead):
                times = sum(1 for r in respawned if r.split(" ", 1)[0] == n)
                if n in RESPAWN and sim is None and times < RESPAWN_LIMIT:
                    print(f"{PROG}: node '{n}' exited with code {rc}: respawning it",
                          file=sys.stderr, flush=True)
                    respawned.append(f"{n} (exit code {rc})")
                    procs[n] = start_node(specs[n], params_file, env, logs, append=True,
                                          round_ns=rounds.get(n, 0))
                    dead.remove((n, rc))
            if dead:
                failed, rc = dead[0]
                code = EXIT_NODE_FAILED
                reason = f"node '{failed}' exited with code {rc}"
                tail = _tail(logs / f"{failed}.log")
                if tail:
                    reason += f"; its last log lines:\n{tail}"
                break
            if sim is not None:
                if sim != 0:
                    failed, code = "simulator", EXIT_NODE_FAILED
                    reason = f"node 'simulator' exited with code {sim}"
                    tail = _tail(logs / "simulator.log")
                    if tail:
                        reason += f"; its last log lines:\n{tail}"
                break
            time.sleep(0.05)
    finally:
        stopped.update(n for n, p in procs.items() if _state(p.pid) == "T")
        # (a respawned node's first process is no longer in procs: its files count too)
        killed = _stop_all(procs, unclean=bool(respawned))
    return code, failed, reason, killed, respawned


def start_node(spec: NodeSpec, params_file: Path, env: dict[str, str], logs: Path,
               append: bool = False, round_ns: int = 0) -> subprocess.Popen:
    """Start a node's console script in a session of its own (a Ctrl-C in the terminal reaches
    vortex-sil only, which stops the nodes in order); output to ``logs/<node>.log`` (appended
    to when respawned), the simulator's progress lines to this terminal."""
    logs.mkdir(exist_ok=True)
    with open(logs / f"{spec.name}.log", "ab" if append else "wb") as log:
        cmd = node_command(spec, round_ns) + ["--ros-args", "--params-file", str(params_file),
                                    *namespace_args(env)]
        return subprocess.Popen(cmd, env=env, stdin=subprocess.DEVNULL,
                                stdout=None if spec.name == "simulator" else log, stderr=log,
                                start_new_session=True,
                                preexec_fn=_child_setup(os.getpid(),
                                                        BACKGROUND_NICE.get(spec.name, 0)))


def namespace_args(env: dict[str, str]) -> list[str]:
    """The ROS arguments that put a node in the run's namespace (``$VORTEX_NAMESPACE``, set by
    :func:`run_sil`; none at the root)."""
    ns = env.get(NAMESPACE_VAR, "/")
    return [] if ns == "/" else ["-r", f"__ns:={ns}"]


def _child_setup(parent: int, nice: int):
    """What a node's process does between fork and exec: SIGTERM when vortex-sil dies (even by
    SIGKILL: the kernel's parent-death signal; the node stops cleanly and the recorder finalises
    the bag), exit at once if it already did, then its CPU priority. SIGINT is ignored until
    the node's own handler takes it (node.StopFlag): Python then installs no KeyboardInterrupt
    of its own, so a stop that comes while the node is still importing or starting is no
    traceback (:func:`_stop_signal` sends such a node SIGTERM)."""
    def setup() -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if _prctl is not None:
            _prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        if os.getppid() != parent:
            os._exit(1)
        if nice:
            os.nice(nice)
    return setup


def _stop_signal(pid: int) -> signal.Signals:
    """SIGINT for a node that handles it (its StopFlag is installed: it stops cleanly, the
    recorder finalises its bag), else SIGTERM: a node still starting up ignores SIGINT
    (:func:`_child_setup`), and the default action of SIGTERM ends it without a traceback."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return signal.SIGINT
    for line in status.splitlines():
        if line.startswith("SigCgt:"):
            caught = int(line.split()[1], 16)
            return signal.SIGINT if caught >> (signal.SIGINT - 1) & 1 else signal.SIGTERM
    return signal.SIGINT


def _stop_all(procs: dict[str, subprocess.Popen], unclean: bool = False) -> list[str]:
    """SIGINT to every running node at once but the recorder (the simulator has stopped, so
    nothing new is published; each waits until its subscribers have acknowledged what it
    sent), then, once they are gone, to the recorder (it drains what is in flight and finalises
    the bag). A node that does not exit within STOP_TIMEOUT_S gets SIGTERM (a second signal:
    it logs where its threads were and exits), then SIGKILL; it is returned as killed.
    ``unclean``: a process of the run died before (a respawned node), so its files are
    removed too."""
    killed = []
    live = [n for n in procs if procs[n].poll() is None]
    for group in ([n for n in live if n != "recorder"], [n for n in live if n == "recorder"]):
        for n in group:
            try:
                if _state(procs[n].pid) == "T":
                    os.kill(procs[n].pid, signal.SIGCONT)    # stopped: let it see the SIGINT
                os.kill(procs[n].pid, _stop_signal(procs[n].pid))
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for n in group:
            try:
                procs[n].wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                killed.append(n)
                try:
                    # a second signal: the node prints where it hung into its log and exits
                    os.kill(procs[n].pid, signal.SIGTERM)
                    procs[n].wait(timeout=2.0)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    try:
                        os.killpg(procs[n].pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass
                    procs[n].wait()
    died_by_signal = any(p.returncode is not None and p.returncode < 0 for p in procs.values())
    if killed or died_by_signal or unclean:
        clean_shm()          # a process that did not exit cleanly leaves its /dev/shm files
    return killed


def clean_shm() -> None:
    """Remove the Fast DDS shared-memory files that processes killed by a signal left.

    ``fastdds shm clean`` removes the segments whose lock file says their owner is gone, but not
    the port segments that lost their lock file with the process (a SIGKILLed node leaves
    ``fastrtps_port*`` files while it reports "0 zombie ports"; docs/design.md, "rclpy and Fast
    DDS"). So also remove every
    ``/dev/shm/fastrtps_*`` (and its ``sem.*_mutex``) that no live process has mapped or open.
    """
    exe = Path(sys.executable).parent / "fastdds"
    cmd = str(exe) if exe.is_file() else shutil.which("fastdds")
    if cmd:
        subprocess.run([cmd, "shm", "clean"], stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, check=False)
    remove_unused_shm()


def shm_held_by(pid: int | str) -> set[str]:
    """Names of the /dev/shm files process ``pid`` has mapped or open (empty once it is gone)."""
    held = set()
    d = Path("/proc") / str(pid)
    try:
        for line in (d / "maps").read_text().splitlines():
            if "/dev/shm/" in line:
                held.add(line.rsplit("/dev/shm/", 1)[1].split(" (deleted)")[0].strip())
        for fd in (d / "fd").iterdir():
            target = os.readlink(fd)
            if target.startswith("/dev/shm/"):
                held.add(target[len("/dev/shm/"):])
    except OSError:
        pass
    return held


def shm_in_use() -> set[str]:
    """Names of the /dev/shm files some live process has mapped or open."""
    used: set[str] = set()
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            used |= shm_held_by(d.name)
    return used


#: A Fast DDS lock file younger than this may belong to a participant still setting up [s].
SHM_SETTLE_S = 2.0


def _owner_gone(lock: Path) -> bool:
    """Whether the Fast DDS segment or port of ``lock`` (its ``<name>_el`` file) has lost its
    owner: a live owner holds an flock on it (held while the participant lives, free after its
    SIGKILL); a lock younger than :data:`SHM_SETTLE_S` is taken as owned."""
    try:
        if time.time() - lock.stat().st_mtime < SHM_SETTLE_S:
            return False
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return True
    finally:
        os.close(fd)


def remove_unused_shm(shm: Path = Path("/dev/shm")) -> list[str]:
    """Delete the Fast DDS files in ``shm`` that are garbage; returns their names.

    Garbage: a segment or port whose owner is gone (:func:`_owner_gone`), with its lock and
    semaphore, even while another process still maps it (a participant that wrote to a killed
    one's port keeps it mapped, and nobody removes it when that one exits: 4 files after a
    SIGKILL of the simulator with an outside node attached); and any file no live process has
    mapped or open (a port that lost its lock file with the process)."""
    try:
        names = [p.name for p in shm.iterdir() if p.name.startswith(("fastrtps_", "sem.fastrtps_"))]
    except OSError:
        return []
    used = shm_in_use()
    gone = {n[:-len("_el")] for n in names if n.endswith("_el") and _owner_gone(shm / n)}
    removed = []
    for name in names:
        base = name[len("sem."):-len("_mutex")] if name.startswith("sem.") else name
        base = base[:-len("_el")] if base.endswith("_el") else base
        if base not in gone and (name in used or base in used or f"{base}_el" in used
                                 or f"{base}_el" in names):
            continue
        try:
            (shm / name).unlink()
            removed.append(name)
        except OSError:
            pass
    return removed


# ----------------------------------------------------------------------------- composed
def run_composed(nodes: Sequence[NodeSpec], params_file: Path, env: dict[str, str],
                 stop: StopFlag, watch: dict[str, subprocess.Popen] | None = None,
                 rounds: dict[str, int] | None = None,
                 ) -> tuple[int, str | None, str, dict[str, dict[str, Any]]]:
    """Every node in this process on one executor; the processes in ``watch`` (the recorder)
    must stay alive meanwhile; ``rounds`` as for :func:`run_processes`. Returns (code, failed,
    reason, stats)."""
    watch = watch or {}
    rounds = rounds or {}
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from vortex_msgs_py.bus import LocalBus
    from vortex_msgs_py.runtime import make_executor, spin_nodes

    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID",
                                           "ROS_LOG_DIR", "VORTEX_STATS_DIR",
                                           "FASTRTPS_DEFAULT_PROFILES_FILE")})
    context = rclpy.Context()
    rclpy.init(args=[PROG, "--ros-args", "--params-file", str(params_file)], context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    built = []
    code, failed, reason = 0, None, ""
    stats: dict[str, dict[str, Any]] = {}
    bus = LocalBus((spec.name for spec in nodes), sim_time=True)
    try:
        for spec in nodes:
            try:
                cls = sil_class(spec.node_class(), spec.name, rounds.get(spec.name, 0))
                built.append(cls(context=context, bus=bus,
                                 namespace=env.get(NAMESPACE_VAR, "/")))
            except ValueError as exc:
                return 2, spec.name, f"node '{spec.name}': {exc}", stats
        executor = make_executor(context=context)
        try:
            code = spin_nodes(built, executor, stop,
                              check=lambda: any(p.poll() is not None for p in watch.values()),
                              bus=bus)
        except Exception as exc:  # noqa: BLE001 - a callback raised: report it, stop cleanly
            code, reason = EXIT_NODE_FAILED, f"a node raised {type(exc).__name__}: {exc}"
        dead = [(n, p.returncode) for n, p in watch.items() if p.poll() is not None]
        if dead and not stop.set:
            failed = dead[0][0]
            code, reason = EXIT_NODE_FAILED, f"node '{failed}' exited with code {dead[0][1]}"
        elif stop.set:
            code, reason = EXIT_INTERRUPTED, "interrupted"
        elif code:
            failed = next((n.get_name() for n in built if n.exit_code), None)
            reason = reason or f"node '{failed}' failed (exit code {code})"
            code = EXIT_NODE_FAILED
        executor.shutdown(timeout_sec=1.0)
    finally:
        for n in built:                   # the recorder (a process) may still be behind
            n.flush()
        for n in built:
            stats[n.get_name()] = n.stats()
            write_stats(n)
            n.destroy_node()
        rclpy.try_shutdown(context=context)
    return code, failed, reason, stats


# ----------------------------------------------------------------------------- the run
def run_sil(scenario: Scenario, *, bag: Path | None = None, real_time: bool = False,
            composed: bool = False, duration: float | None = None,
            topics: Sequence[str] | None = None, run_dir: Path | None = None,
            namespace: str = "/", outside: Sequence[str] = ()) -> SilResult:
    """Run ``scenario`` on the graph; record to ``bag`` if given; every node in ``namespace``
    (the topics are relative: ``/manta/odometry``). See the module docstring."""
    namespace = C.check_namespace(namespace)
    run_dir = Path(run_dir or tempfile.mkdtemp(prefix="vortex-sil-"))
    (run_dir / "stats").mkdir(parents=True, exist_ok=True)
    nodes = graph_nodes(bag is not None, scenario.world is not None, scenario.mission is not None)
    params = sil_parameters(scenario, real_time=real_time, duration=duration, bag=bag,
                            topics=topics, nodes=nodes, composed=composed, run_dir=run_dir,
                            namespace=namespace, outside=outside)
    check_parameters(params, nodes, scenario.source)
    round_ns = lockstep_round_ns(params)
    rounds = {n: round_ns for n in lockstep_participants(nodes, real_time, outside)} \
        if round_ns else {}
    check_faults(scenario, params["simulator"]["ros__parameters"]["vehicle_file"])
    params_file = run_dir / "params.yaml"
    # (rcl's params-file parser refuses YAML aliases, which a shared object would produce)
    params_file.write_text(yaml.dump(params_file_sections(params), Dumper=_NoAliases,
                                     sort_keys=False))
    lock = DomainLock()
    stop = StopFlag()
    t0 = time.monotonic()
    stopped: set[str] = set()
    try:
        env = ros_environment(lock.domain, run_dir)
        env[NAMESPACE_VAR] = namespace
        if composed:
            # The recorder stays a process of its own, as rosbag2 record would: in the
            # simulation's process it would take a third of the step time.
            procs = {n.name: start_node(n, params_file, env, run_dir / "logs")
                     for n in nodes if n.name == "recorder"}
            try:
                code, failed, reason, stats = run_composed(
                    [n for n in nodes if n.name != "recorder"], params_file, env, stop, procs,
                    rounds)
            finally:
                killed = _stop_all(procs)
            respawned = []
        else:
            code, failed, reason, killed, respawned = run_processes(nodes, params_file, env,
                                                                    run_dir, stop, stopped,
                                                                    rounds)
            stats = {}
        for f in sorted((run_dir / "stats").glob("*.json")):
            try:
                stats.setdefault(f.stem, json.loads(f.read_text()))
            except ValueError:              # a node killed while writing it
                pass
    finally:
        stop.restore()
        lock.release()
    sim = stats.get("simulator", {})
    if code and failed == "simulator" and sim.get("stalled"):
        # the simulator only sees that no forces came: find who did not answer
        culprit, why = blame_stall(stats, sim, stopped, [n.name for n in nodes])
        failed, reason = culprit, f"{sim['stalled']}: {why}"
    result = SilResult(exit_code=code, failed=failed, reason=reason, stats=stats, bag=bag,
                       wall_s=time.monotonic() - t0, run_dir=run_dir, killed=killed,
                       respawned=respawned)
    if code == 0:
        problems = run_problems(result, lockstep=not real_time,
                                expected=[n.name for n in nodes])
        if problems:
            result.exit_code = EXIT_INCOMPLETE
            result.reason = "the run is incomplete: " + "; ".join(problems)
    return result


def read_back(scenario: Scenario, result: SilResult, bag: Path, topics: Sequence[str] | None,
              figure: str | None):
    """What the summary says of a finished run, read from its bag: (metrics of a route, the
    hull's closest approaches, the contacts not meant, the mission run), each None when the
    run or the bag has none; ``result``'s exit code and reason are set for a failed mission
    (5), a collision (6) or a bag that cannot be read (4)."""
    metrics = None
    approaches = None
    unmeant = None
    mission = None
    if result.exit_code == 0 and bag.exists():
        from vortex_msgs_py.bag import BagError
        from .bag_metrics import BagDataError, bag_metrics, read_mission, read_odometry, read_run
        try:
            if scenario.mission is not None:
                mission = read_mission(bag)
                if not mission.complete:
                    result.exit_code = EXIT_MISSION_FAILED
                    result.reason = (f"the mission ended in '{mission.outcome}'" if mission.states
                                     and mission.outcome.startswith("MissionFailed") else
                                     f"the mission did not end (last state "
                                     f"'{mission.outcome or 'none'}') within the run")
            elif topics is None or {C.ODOMETRY.name, C.REFERENCE.name, C.SEGMENTS.name} <= set(topics):
                run = read_run(bag)
                metrics = bag_metrics(run)
                if figure:
                    from .bag_metrics import bag_figure
                    from .plots import save
                    save(bag_figure(run, metrics, scenario.name, scenario.description),
                         figure)
            if scenario.world is not None and (topics is None or C.ODOMETRY.name in topics):
                from .shapes import load_hull
                from .world import hull_clearances
                t, eta, nu = read_odometry(bag)
                approaches = hull_clearances(scenario.world, load_hull(), t, eta)
                # meant is only the buoy a TouchBuoys task touches: a route touches nothing
                touch = [] if mission is None else mission.task_windows(
                    k.name for k in scenario.mission.tasks if k.kind == "TouchBuoys")
                unmeant = unmeant_contacts(approaches, touch)
                if unmeant:
                    hits = ", ".join(f"{a.name} at {a.reached_at:.1f} s" for a in unmeant)
                    if result.exit_code == 0:
                        result.exit_code = EXIT_COLLISION
                        result.reason = f"collision: the hull touched {hits}"
                    else:
                        result.reason += f"; and the hull touched {hits}"
                if mission is not None and figure:
                    from .mission_plot import mission_figure
                    from .plots import save
                    save(mission_figure(scenario.world, t, eta, nu, mission.states, mission.modes,
                                        mission.risk_windows(), approaches,
                                        f"{scenario.name}: {scenario.description}"), figure)
        except (BagError, BagDataError) as exc:      # no metrics from a partial bag
            result.exit_code = EXIT_INCOMPLETE
            result.reason = f"the bag is incomplete: {exc}"
            metrics = approaches = mission = unmeant = None
    return metrics, approaches, unmeant, mission


def main_args(argv: Sequence[str] | None) -> int:
    parser = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="path_a",
                        help="scenario file or name in config/scenarios/ (default: path_a)")
    parser.add_argument("--record", metavar="FILE.mcap", help="record the contract topics here")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="record only these topics (default: every contract topic)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--processes", action="store_true",
                      help="every node its own process (default, as deployed)")
    mode.add_argument("--composed", action="store_true", help="every node in this process")
    parser.add_argument("--real-time", action="store_true", help="pace sim time to the wall clock")
    parser.add_argument("--namespace", metavar="NS", default="/",
                        help="run every node in this ROS namespace, e.g. /manta (default: the "
                        "root); the bag then has /manta/odometry, ...")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="stop after S seconds of sim time (default: the scenario's)")
    parser.add_argument("--json", metavar="FILE", help="write the summary metrics here")
    parser.add_argument("--figure", metavar="FILE.png", help="draw the run's summary figure "
                        "(map, path errors, heading, speed, depth, thruster forces)")
    parser.add_argument("--outside-rounds", action="append", default=[], metavar="NODE",
                        help="leave NODE (e.g. risk_manager) out of a mission's lockstep "
                             "rounds: it runs on sim time as on the robot, so that stopping it "
                             "does not stop the simulation (the run does not repeat)")
    parser.add_argument("--keep-run-dir", action="store_true",
                        help="keep the run directory (params, logs, stats) and print its path")
    args = parser.parse_args(argv)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration: must be a number > 0, got {args.duration}")
    if args.topics:
        for t in args.topics:
            C.topic(t)
        if not args.record:
            raise ValueError("--topics: only with --record")
    for n in args.outside_rounds:
        if n not in C.LOCKSTEP_PARTICIPANTS:
            raise ValueError(f"--outside-rounds: {n!r} is not one of "
                             f"{', '.join(C.LOCKSTEP_PARTICIPANTS)}")
    if args.figure and not args.figure.endswith(".png"):
        raise ValueError(f"--figure: '{args.figure}' should end in .png")
    if args.record and not args.record.endswith(".mcap"):
        raise ValueError(f"--record: '{args.record}' should end in .mcap")
    scenario = load_scenario(args.scenario)
    keep_bag = args.record is not None
    run_dir = Path(tempfile.mkdtemp(prefix="vortex-sil-"))
    final = Path(args.record).resolve() if keep_bag else None
    if final is not None:
        final.parent.mkdir(parents=True, exist_ok=True)
        # recorded under a name of this run's own, renamed into place once finalised: two runs
        # recording to the same file at once each read their own bag (the last one stays)
        bag = final.with_name(f"{final.stem}.{os.getpid()}.part.mcap")
    else:
        bag = run_dir / "run.mcap"
    try:
        result = run_sil(scenario, bag=bag, real_time=args.real_time, composed=args.composed,
                         duration=args.duration, topics=args.topics, run_dir=run_dir,
                         namespace=args.namespace, outside=args.outside_rounds)
    except ValueError:                     # refused before anything started
        shutil.rmtree(run_dir, ignore_errors=True)
        raise
    try:
        metrics, approaches, unmeant, mission = read_back(scenario, result, bag, args.topics,
                                                          args.figure)
    finally:                             # the bag goes into place whatever its reading met
        if final is not None and bag.exists():
            os.replace(bag, final)
            result.bag = final
    if result.exit_code == EXIT_INTERRUPTED and final is not None and not final.exists():
        result.reason += " before the recorder had begun: no bag"
    print(format_summary(scenario, result, metrics, args.composed, args.real_time, approaches,
                         mission, unmeant))
    if result.killed:
        print(f"{PROG}: warning: killed {', '.join(result.killed)} (did not stop within "
              f"{STOP_TIMEOUT_S:g} s)", file=sys.stderr)
    if (metrics or approaches or mission) and args.json:
        out: dict[str, Any] = {"scenario": scenario.name, **(metrics or {})}
        if mission is not None:
            out["mission"] = mission.outcome
            out["mission_states"] = [[t, s] for t, s in mission.states]
            out["risk_windows"] = [list(w) for w in mission.risk_windows()]
            out["respawned"] = result.respawned
        if approaches is not None:
            out["closest_approach"] = approaches_json(approaches, unmeant)
            out["collision"] = bool(unmeant)
        tmp = Path(f"{args.json}.{os.getpid()}.part")
        tmp.write_text(json.dumps(out, indent=1))
        os.replace(tmp, args.json)
    if result.exit_code:
        print(f"{PROG}: error: {result.reason}", file=sys.stderr)
    if args.keep_run_dir or result.exit_code:
        print(f"{PROG}: run directory (params, logs, stats): {run_dir}", file=sys.stderr)
    else:
        shutil.rmtree(run_dir, ignore_errors=True)
    return result.exit_code


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``vortex-sil``."""
    return run_cli(PROG, main_args, argv)
