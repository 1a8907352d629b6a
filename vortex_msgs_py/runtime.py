"""The process around the nodes: the executor, the stop signals, the spin loop, the launcher
watch, and the ``main()`` of a node's console script (:func:`run_node`), in the shape of
ros2/examples' ``main()``: init, construct, spin, clean up, ``try_shutdown()``."""
from __future__ import annotations

import gc
import os
import signal
import sys
import time
from typing import TYPE_CHECKING, Callable, Sequence

import rclpy
from rclpy.signals import SignalHandlerOptions

from vortex_common.config import load_yaml

from .parameters import check_params_file_syntax, params_files

if TYPE_CHECKING:
    from .bus import LocalBus
    from .node import VortexNode

#: Exit code of a node refused at start-up (bad parameter or configuration), as argparse uses.
EXIT_CONFIG = 2
#: Signals that stop a node cleanly: Ctrl-C, kill, and SIGHUP (its terminal or SSH session
#: closed, or its launcher died: vortex-sil sets the parent-death signal to SIGTERM).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: Environment variable naming the launcher's PID; a node whose parent is no longer it stops.
PARENT_PID_VAR = "VORTEX_PARENT_PID"
#: A stop signal this long after the first while the node is still stopping ends it at once [s].
ESCAPE_AFTER_S = 2.0


def is_ros_error(exc: BaseException) -> bool:
    """Whether ``exc`` is an RCLError of rclpy's C layer (bad ROS arguments, a ROS_DOMAIN_ID
    DDS cannot use, a context that is gone). rclpy raises it (and its subclasses) as a
    RuntimeError of its extension module and exports it from no public module, so it is told
    from the RuntimeErrors of the node's own code by its class's name and module."""
    return isinstance(exc, RuntimeError) and any(
        c.__name__ == "RCLError" and c.__module__.split(".")[0] == "rclpy"
        for c in type(exc).__mro__)


def ros_defaults() -> None:
    """Keep DDS on loopback unless the user chose otherwise (docs/design.md, "rclpy and Fast
    DDS": otherwise discovery multicast leaves the machine)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def make_executor(context=None):
    """The executor of every node: rclpy's EventsExecutor (faster per hop than the
    single-threaded one) driven by a spin_once loop (its ``spin()`` is not used: docs/design.md,
    "rclpy and Fast DDS"); ``VORTEX_EXECUTOR=single``
    selects the SingleThreadedExecutor."""
    if os.environ.get("VORTEX_EXECUTOR", "events") == "single":
        return rclpy.executors.SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


class StopFlag:
    """SIGINT/SIGTERM/SIGHUP set a flag instead of raising (rclpy's own handlers are off, which
    exits cleanly: docs/design.md, "rclpy and Fast DDS"). Another one at least
    :data:`ESCAPE_AFTER_S` after the first, while that one is being handled, ends the process at
    once (exit 128 + signal) after printing where every thread was: a stop that hangs (rclpy
    can hang in shutdown) cannot keep a node alive past the next signal, which is what launch
    and vortex-sil send. (Signals in quick succession are one request to stop.)"""

    def __init__(self) -> None:
        self.set = False
        self.signal = 0
        self._first = 0.0
        self._old = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}

    def _handle(self, signum, _frame) -> None:
        if self.set and time.monotonic() - self._first >= ESCAPE_AFTER_S:
            import faulthandler
            print(f"second {signal.Signals(signum).name} while stopping: exiting now; "
                  "where each thread was:", file=sys.stderr, flush=True)
            faulthandler.dump_traceback(all_threads=True)
            os._exit(128 + signum)
        if not self.set:
            self._first = time.monotonic()
        self.set = True
        self.signal = signum

    def restore(self) -> None:
        """Put back the handlers there were before."""
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


def nodes_done(nodes: Sequence[VortexNode]) -> bool:
    for n in nodes:
        if n.done:
            return True
    return False


def spin_nodes(nodes: Sequence[VortexNode], executor, stop: StopFlag,
               check: Callable[[], bool] | None = None, bus: LocalBus | None = None) -> int:
    """Spin until a signal, rclpy shutdown, a node has set ``done``, or ``check()`` is true
    (looked at every few events). With a ``bus``, its queue is drained in batches between the
    executor's events (timers, /clock, other processes' messages).

    Returns the first nonzero ``exit_code`` of the nodes, else 0.
    """
    for n in nodes:
        executor.add_node(n)
    context = executor.context
    spin_once = executor.spin_once
    i = 0
    try:
        while not stop.set:
            if bus is not None and bus.queue:
                bus.run()
                spin_once(timeout_sec=0.0)
            else:
                spin_once(timeout_sec=0.05)
            i += 1
            if i % 32 == 0 and (not context.ok() or (check is not None and check())):
                break                                # (not free: not after every event)
            if nodes_done(nodes):
                break
    except KeyboardInterrupt:
        pass
    for n in nodes:
        if hasattr(n, "on_shutdown"):
            n.on_shutdown(executor)
    return next((n.exit_code for n in nodes if n.exit_code), 0)


def parent_watch(logger=None) -> Callable[[], bool] | None:
    """A check that is true once the process named by ``$VORTEX_PARENT_PID`` (the launcher) is
    no longer this process's parent (it died; the kernel's parent-death signal, which vortex-sil
    also sets, is the first line; this is the one that needs no Linux); None without it."""
    want = os.environ.get(PARENT_PID_VAR, "")
    if not want.isdigit():
        return None
    parent = int(want)

    def gone() -> bool:
        if os.getppid() == parent:
            return False
        if logger is not None:
            logger.warning(f"the launcher (pid {parent}) is gone: stopping")
        return True
    return gone


def run_node(factory: Callable[..., VortexNode], name: str,
             args: Sequence[str] | None = None,
             on_exit: Callable[[VortexNode], None] | None = None) -> int:
    """The ``main()`` of a node console script: init, construct, spin, clean up;
    ``on_exit(node)`` once it stopped, before it is destroyed (vortex-sil's stats file:
    vortex_sim.attach).

    A refused parameter or configuration is one line ``<name>: error: ...`` and exit code 2:
    also a params file that cannot be read, and a params-file section for this node with an
    unknown parameter or a value of the wrong type, whichever file of a stack it is in.
    """
    ros_defaults()
    argv = list(sys.argv if args is None else args)
    try:
        files = [(f, load_yaml(f)) for f in params_files(argv)]
        for f, data in files:
            check_params_file_syntax(f, data)
    except ValueError as exc:       # ConfigError or ParameterError naming the file
        print(f"{name}: error: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:     # bad ROS arguments, or a ROS_DOMAIN_ID DDS cannot use
        if not is_ros_error(exc):
            raise
        print(f"{name}: error: ROS: {str(exc).splitlines()[0]}", file=sys.stderr)
        return EXIT_CONFIG
    stop = StopFlag()
    node = None
    code = 0
    try:
        node = factory(params_files=files, command_line=argv)
        # rclpy's first log line in a process inspects its caller's source (milliseconds, more
        # on a loaded machine): pay it now, not in the control chain
        node.get_logger().info("ready")
        # What exists now lives as long as the process: out of the collector's sight, so that
        # its collections (every ~700 allocations, and the hot path allocates) stay short.
        gc.collect()
        gc.freeze()
        executor = make_executor()
        code = spin_nodes([node], executor, stop, check=parent_watch(node.get_logger()))
        executor.shutdown(timeout_sec=1.0)
    except ValueError as exc:       # ParameterError, ConfigError and every core error
        print(f"{name}: error: {exc}", file=sys.stderr)
        code = EXIT_CONFIG
    except RuntimeError as exc:     # e.g. a ROS_DOMAIN_ID DDS cannot use
        if not is_ros_error(exc):
            raise
        print(f"{name}: error: ROS: {str(exc).splitlines()[0]}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.flush()
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
