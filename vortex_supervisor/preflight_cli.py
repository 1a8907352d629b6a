"""vortex-preflight: the dock check of a running graph, as the team does it before the vehicle goes
in the water: every node alive, the params files accepted, the streams present at their rates
and fresh, the kill switch zeroing the thrust, each thruster spun briefly when the operator
confirms; a checklist with PASS/FAIL, exit 1 if anything failed (``--dry-run``: a SIL graph,
nothing spun). The ROS side (a probe node on the graph) of the checks in :mod:`.preflight`."""
from __future__ import annotations

import math
import sys
import time
from typing import Callable, Sequence

from vortex_common.cliutil import ArgumentParser, run_cli
from vortex_common.config import config_path
from vortex_msgs_py import contract as C
from vortex_msgs_py.graph import NODES_BY_NAME

from .preflight import (EXIT_FAILED, PROG, Result, check_nodes, check_params, check_stream,
                        expected_nodes, streams)


class Probe:
    """A node on the graph that listens to the streams, the forces, the pulses and the
    operator's kill switch, and may publish the kill switch and thruster forces."""

    def __init__(self, context, namespace: str, sim_time: bool, topics: Sequence[C.Topic]):
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        self.node = Node("preflight", namespace=namespace, context=context,
                         parameter_overrides=[Parameter("use_sim_time", value=sim_time)])
        n = self.node
        self.heard: dict[str, list[float]] = {t.name: [] for t in topics}
        self.stamp: dict[str, int | None] = {t.name: None for t in topics}
        for t in topics:
            n.create_subscription(t.msg_type, t.ros_name, self._keeper(t.name), C.QOS_SENSOR)
        self.forces: list[tuple[float, list[float]]] = []
        self.pwm: list[tuple[float, list[int]]] = []
        self.kill_state: bool | None = None
        n.create_subscription(C.FORCES.msg_type, C.FORCES.ros_name, lambda m: self.forces.append(
            (time.monotonic(), list(m.data))), C.reader_qos(C.FORCES))
        n.create_subscription(C.PWM.msg_type, C.PWM.ros_name, lambda m: self.pwm.append(
            (time.monotonic(), list(m.data))), C.reader_qos(C.PWM))
        n.create_subscription(C.KILL_SWITCH.msg_type, C.KILL_SWITCH.ros_name, self._on_kill,
                              C.KILL_SWITCH.qos)
        self.pub_kill = n.create_publisher(C.KILL_SWITCH.msg_type, C.KILL_SWITCH.ros_name,
                                           C.KILL_SWITCH.qos)
        self.pub_forces = n.create_publisher(C.FORCES.msg_type, C.FORCES.ros_name, C.FORCES.qos)

    def _keeper(self, name: str) -> Callable:
        def keep(msg) -> None:
            self.heard[name].append(time.monotonic())
            st = getattr(getattr(msg, "header", None), "stamp", None)
            if st is not None:
                self.stamp[name] = st.sec * 1_000_000_000 + st.nanosec
        return keep

    def _on_kill(self, msg) -> None:
        self.kill_state = bool(msg.data)

    def clock_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds


def spin_for(executor, seconds: float, until: Callable[[], bool] | None = None) -> bool:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if until is not None and until():
            return True
        executor.spin_once(timeout_sec=0.02)
    return until() if until is not None else True


def kill_switch_check(probe: Probe, executor, dry_run: bool) -> Result:
    """Publish the kill switch: the allocator must answer with zero forces (and the interface,
    when there, with neutral pulses) within 1 s; then put back what the operator had (released
    only if it was released; in SIL, whose nodes start released, also when nobody said)."""
    from std_msgs.msg import Bool
    before = probe.kill_state
    if before is None and dry_run:
        before = False
    t0 = time.monotonic()
    probe.pub_kill.publish(Bool(data=True))
    zero = lambda: any(t > t0 and not any(f) for t, f in probe.forces)  # noqa: E731
    ok = spin_for(executor, 1.5, zero)
    neutral = all(all(p == 1500 for p in pulses) for t, pulses in probe.pwm if t > t0 + 0.2)
    if before is False:
        probe.pub_kill.publish(Bool(data=False))
        spin_for(executor, 0.2)
    kept = "released again" if before is False else "left on (as the operator had it)"
    if not ok:
        return Result("kill switch", False, "no zero forces within 1.5 s of the kill switch")
    if not neutral:
        return Result("kill switch", False, "zero forces, but the ESC pulses did not go neutral")
    return Result("kill switch", True, f"zero thrust at {time.monotonic() - t0:.2f} s; {kept}")


def spin_check(probe: Probe, executor, j: int, m: int, force_n: float, seconds: float) -> Result:
    """Thruster j alone at ``force_n`` for ``seconds`` (the kill switch released meanwhile, on
    again after): its ESC channel must leave neutral, the others stay."""
    from std_msgs.msg import Bool
    from vortex_msgs_py.convert import forces_msg
    t0 = time.monotonic()
    probe.pub_kill.publish(Bool(data=False))
    spin_for(executor, 0.2)
    f = [0.0] * m
    f[j] = force_n
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        probe.pub_forces.publish(forces_msg(f))
        spin_for(executor, 0.02)
    probe.pub_forces.publish(forces_msg([0.0] * m))
    probe.pub_kill.publish(Bool(data=True))
    spin_for(executor, 0.3)
    moved = {k for t, pulses in probe.pwm if t0 < t < end for k, p in enumerate(pulses)
             if p != 1500}
    name = f"thruster {j}"
    if len(moved) != 1:
        return Result(name, False, f"ESC channels that moved: {sorted(moved) or 'none'}")
    return Result(name, True, f"spun at {force_n:g} N for {seconds:g} s (ESC channel "
                  f"{moved.pop()}); kill switch on again")


def run_checks(args, context, confirm: Callable[[str], bool]) -> list[Result]:
    from vortex_msgs_py.runtime import make_executor
    executor = make_executor(context=context)
    ns = args.namespace
    probe = Probe(context, ns, args.dry_run, [C.ODOMETRY, C.REFERENCE, C.PERCEPTION_OBSTACLES])
    executor.add_node(probe.node)
    try:
        # discovery, then the window the rates are measured over
        spin_for(executor, args.discovery_s)
        for k in probe.heard:
            probe.heard[k].clear()
        spin_for(executor, args.window_s)
        now = time.monotonic()
        present = {name for name, nspace in probe.node.get_node_names_and_namespaces()
                   if nspace.rstrip("/") == ns.rstrip("/")}
        expected = expected_nodes(present, args.dry_run)
        results = check_nodes(expected, present)
        results += check_params(args.params_file, [n for n in expected if n in NODES_BY_NAME],
                                ns)
        clock = probe.clock_ns() if (not args.dry_run or probe.clock_ns() > 0) else None
        for s in streams(expected):
            results.append(check_stream(s, probe.heard[s.topic.name], probe.stamp[s.topic.name],
                                        clock, now, args.window_s))
        results.append(kill_switch_check(probe, executor, args.dry_run))
        m = 8
        for j in range(m):
            if args.dry_run:
                results.append(Result(f"thruster {j}", True, "not spun (dry run)"))
            elif not probe.pwm:
                results.append(Result(f"thruster {j}", False, "no /thrusters/pwm: is the "
                                      "thruster interface running?"))
            elif confirm(f"spin thruster {j} at {args.spin_force:g} N for {args.spin_s:g} s?"):
                results.append(spin_check(probe, executor, j, m, args.spin_force, args.spin_s))
            else:
                results.append(Result(f"thruster {j}", False, "not confirmed by the operator"))
        return results
    finally:
        executor.shutdown(timeout_sec=1.0)
        probe.node.destroy_node()


def ask(question: str) -> bool:
    try:
        return input(f"{PROG}: {question} [y/N] ").strip().lower() in ("y", "yes")
    except EOFError:
        return False


def main_args(argv: Sequence[str] | None) -> int:
    ap = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    ap.add_argument("--dry-run", action="store_true",
                    help="a SIL graph: sim time, the SIL node set, no thruster spun")
    ap.add_argument("--namespace", default="/", help="the graph's namespace (default /)")
    ap.add_argument("--params-file", action="append", default=None,
                    help="a params file the nodes run with (repeatable; default: the package's "
                         "config/nodes.yaml and config/tuning.yaml)")
    ap.add_argument("--window-s", type=float, default=3.0,
                    help="how long the streams are listened to [s] (default 3)")
    ap.add_argument("--discovery-s", type=float, default=2.0,
                    help="how long to wait for the graph first [s] (default 2)")
    ap.add_argument("--spin-force", type=float, default=3.0,
                    help="thrust of each thruster spun [N] (default 3, a low pulse)")
    ap.add_argument("--spin-s", type=float, default=0.5, help="how long each spins [s]")
    ap.add_argument("--yes", action="store_true", help="spin every thruster without asking")
    args = ap.parse_args(argv)
    for key in ("window_s", "discovery_s", "spin_s"):
        v = getattr(args, key)
        if not (math.isfinite(v) and 0.0 < v <= 60.0):
            raise ValueError(f"--{key.replace('_', '-')}: must be in (0, 60], got {v:g}")
    if not (math.isfinite(args.spin_force) and 0.0 < abs(args.spin_force) <= 10.0):
        raise ValueError(f"--spin-force: must be within +-10 N and not 0, got {args.spin_force:g}")
    if not args.namespace.startswith("/"):
        raise ValueError(f"--namespace: must be absolute, got '{args.namespace}'")
    if args.params_file is None:
        args.params_file = [str(config_path("nodes.yaml")), str(config_path("tuning.yaml"))]

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from vortex_msgs_py.runtime import ros_defaults
    ros_defaults()
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        results = run_checks(args, context, (lambda _q: True) if args.yes else ask)
    finally:
        context.try_shutdown()
    for r in results:
        print(r.line())
    failed = [r for r in results if not r.ok]
    print(f"{PROG}: {len(results)} checks, {len(failed)} failed"
          + (": " + ", ".join(r.name for r in failed) if failed else ""))
    sys.stdout.flush()
    return EXIT_FAILED if failed else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Console script ``vortex-preflight``."""
    return run_cli(PROG, main_args, argv)
