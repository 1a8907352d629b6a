"""rclpy node of the simulator: thruster forces in, odometry and /clock out.

Lockstep (the default for SIL): the simulator publishes /clock and /odometry for step k, then
waits for the thruster forces that answer it before it integrates to step k+1. The chain
guidance -> controller -> allocator answers each odometry exactly once, so the run is
deterministic and as fast as the hops allow. The wait is event-driven (the forces callback
advances the simulation), so the same node works alone in its process or composed with the
others in one executor. In a mission (``lockstep_round_s``), the supervisor and the perception
emulator run in rounds the simulator holds before the chain answers a round step's odometry
(vortex_sim/lockstep.py). Real time: a steady timer steps the plant every period with the
latest forces, and the odometry -> forces latency is measured.
"""
from __future__ import annotations

import math
import time

import numpy as np
from rclpy.clock import Clock, ClockType

from vortex_common.latency import LatencyHistogram, StampRing
from vortex_control.vehicle import load_vehicle
from vortex_msgs_py import contract as C
from vortex_msgs_py.cdr import OdometryEncoder, forces_from_cdr
from vortex_msgs_py.convert import (battery_msg, clock_msg, health_msg, leak_msg,
                                    mission_state_from_msg, stamp_ns)
from vortex_msgs_py.node import FRAME_PARAMS, VortexNode
from vortex_msgs_py.parameters import Param, ParameterError
from vortex_msgs_py.runtime import run_node

from .faults import FaultSchedule, describe
from .model import PlantParams, VehicleModel
from .scenario import load_scenario
from .sensor_faults import Battery, SensorFaults

NS = 1_000_000_000
#: The battery is reported every this much sim time (twice a second: a reader that calls an
#: input stale after 1 s does not flicker) [ns].
BATTERY_PERIOD_NS = NS // 2
#: Exit code when the lockstep stalls (a node of the chain stopped answering).
EXIT_STALLED = 3
#: Publication times of the odometry kept for the chain latency (the latest this many steps).
TIMES_KEPT = 65_536

SIMULATOR_PARAMS = (
    Param("vehicle_file", "vehicle.yaml", "vehicle description of the plant"),
    Param("scenario_file", "", "scenario (start pose, model error alpha, bias, thruster time "
          "constant, last waypoint, duration, settle); empty: start at the origin, nominal plant, run until stopped"),
    Param("step_s", 0.02, "simulation step = odometry period [s]", low=1e-4, high=1.0),
    Param("clock_period_s", 0.1, "publish /clock every this much sim time (rounded to whole "
          "steps) [s]. Every node with use_sim_time takes each /clock, so a /clock every step "
          "would cost 6 deliveries a step; the stale-input checks and the watchdog need 0.1 s, "
          "and messages carry their own stamps",
          low=1e-4, high=10.0),
    Param("substeps", 1, "RK4 steps of the plant per simulation step", low=1, high=100),
    Param("real_time", False, "pace the steps to the wall clock with the latest forces; false: "
          "lockstep, each step waits for the forces answering its odometry (deterministic)"),
    Param("duration_s", 0.0, "stop after this much sim time [s]; 0: the scenario's duration_s "
          "(none without a scenario)", low=0.0, high=1e6),
    Param("arrival_radius_m", 0.05, "the run ends settle_s (scenario) after the vehicle first "
          "came this close to the last waypoint [m]", low=1e-4, high=100.0),
    Param("wait_for_subscribers", "", "before the first step, wait until each of these topics "
          "has this many subscribers (topic:count,...; contract.expected_subscribers of the "
          "graph's nodes) and /thrusters/forces a publisher, then startup_settle_s more; empty: "
          "start at once"),
    Param("startup_settle_s", 0.3, "wait this long after the graph is seen complete, so that "
          "every other participant has matched too [s wall]", low=0.0, high=60.0),
    Param("startup_timeout_s", 30.0, "give up if the graph is not there after this long [s wall]",
          low=0.1, high=600.0),
    Param("resend_period_s", 0.5, "lockstep: resend the first step this often until the chain "
          "answers it (a message sent just after discovery can be lost) [s wall]",
          low=0.01, high=60.0),
    Param("first_step_settle_s", 0.2, "lockstep: after the first answer, wait this long for "
          "answers to resent copies of the first step before going on [s wall]",
          low=0.0, high=10.0),
    Param("stall_timeout_s", 10.0, "lockstep: give up if no forces answer a step within this "
          "long [s wall]", low=0.1, high=600.0),
    Param("progress", False, "print progress (sim time, real-time factor) every 5 s on stdout"),
    Param("lockstep_round_s", 0.0, "lockstep: hold a round of the supervisor and the "
          "perception emulator (vortex_sim.lockstep) at each multiple of this much sim time, "
          "before the chain answers that step's odometry (vortex-sil sets it for a mission); "
          "0: no rounds [s]", low=0.0, high=60.0),
    Param("lockstep_participants", "", "lockstep rounds: the nodes taking part, "
          "comma-separated (vortex-sil sets them)"),
    Param("recorder_lag_s", 0.0, "lockstep: hold the next step while the recorder's "
          "/recorder/progress is more than this much sim time behind (until it is within half "
          "of it), and at the end wait until it has caught up, so that no queue towards a "
          "recorder starved of CPU overflows (the stream queues hold 1000 messages: 20 s at "
          "50 Hz); 0: no recorder to wait for [s]", low=0.0, high=18.0),
)


class SimulatorNode(VortexNode):
    """The 6-DOF plant (4.9) of :mod:`vortex_sim.model` behind /thrusters/forces -> /odometry.

    The run ends (``done``, exit code 0) at ``duration_s``, or ``settle_s`` after the vehicle
    first came within ``arrival_radius_m`` of the last waypoint, whichever comes first; a
    stalled lockstep ends it with exit code 3. (The end is decided on the plant's own state:
    the control mode arrives asynchronously to the lockstep, so ending on it would make the
    length of a run vary by a step.)
    """

    PARAMS = (*SIMULATOR_PARAMS, *FRAME_PARAMS)

    def __init__(self, **kwargs) -> None:
        super().__init__("simulator", self.PARAMS, **kwargs)
        p = self.p
        vehicle = load_vehicle(p["vehicle_file"])
        self.goal: np.ndarray | None = None
        self.mission = False
        faults = ()
        self.sensor_faults = SensorFaults()
        if p["scenario_file"]:
            sc = load_scenario(p["scenario_file"])
            self.goal = sc.waypoints[-1] if sc.waypoints is not None else None
            self.mission = sc.mission is not None
            plant = PlantParams.from_vehicle(vehicle, alpha=sc.alpha, bias=sc.bias,
                                             bias_slow=sc.bias_slow, bias_period=sc.bias_period,
                                             time_constant=sc.thruster_time_constant)
            eta0, duration, self.settle = sc.eta0, sc.duration, sc.settle
            faults = sc.thruster_faults
            self.sensor_faults = sc.sensor_faults
        else:
            plant = PlantParams.from_vehicle(vehicle)
            eta0, duration, self.settle = np.zeros(6), math.inf, math.inf
        if p["duration_s"] > 0.0:
            duration = p["duration_s"]
        self.model = VehicleModel(plant, eta0=eta0)
        self.m = plant.n_thrusters
        self.faults = FaultSchedule(faults, self.m, p["scenario_file"])
        self.fired: list[tuple[float, str]] = []
        self.step_ns = int(round(p["step_s"] * NS))
        self.clock_every = max(1, int(round(p["clock_period_s"] * NS / self.step_ns)))
        self.n_steps = math.inf if math.isinf(duration) else int(math.ceil(duration * NS / self.step_ns))
        self.sub_dt = p["step_s"] / p["substeps"]
        self.lockstep = not p["real_time"]
        self.k = 0
        self.f = np.zeros(self.m)
        self.t_arrived_ns: int | None = None
        self.waiting = False          # lockstep: odometry k is out, its forces are not yet in
        self.first_answer: float | None = None   # wall time of the first answer to step 0
        self.last_send = 0.0
        self.clock_due: int | None = None      # real time: a /clock to publish after the answer
        try:
            self.wanted = C.parse_expected(p["wait_for_subscribers"])
        except ValueError as exc:
            raise ParameterError(f"wait_for_subscribers: {exc}") from None
        self.seen_complete: float | None = None
        self.resends = 0
        self.started = False
        self.unsolicited = 0          # forces that answered no step (the allocator's watchdog)
        self.wall0 = time.monotonic()
        self.wait_since = self.wall0
        self.last_progress = self.wall0
        self.sent_wall: int | None = None      # perf_counter_ns when odometry k was published
        self.latency_us = LatencyHistogram()    # round trip odometry -> forces, steady state
        self.odometry_times = StampRing(TIMES_KEPT)   # (stamp, CLOCK_MONOTONIC ns)
        # flow control towards the recorder (lockstep): its progress, and waits for it
        self.lag_ns = int(p["recorder_lag_s"] * NS) if self.lockstep else 0
        self.recorder_ns = 0
        self.last_sent_ns = 0
        self.holds = 0
        self.held_s = 0.0                        # wall time spent waiting for the recorder
        self.stalled: str | None = None          # why the lockstep stalled waiting for forces
        self.pub_clock = self.publisher(C.CLOCK)
        self.pub_odom = self.publisher(C.ODOMETRY)
        self.progress_sub = self.subscribe(C.RECORDER_PROGRESS, self.on_recorder_progress)
        self.pub_health = self.publisher(C.HEALTH)
        # the vehicle's battery (the scenario's, else a full one) and leak sensor
        self.battery = self.sensor_faults.battery or Battery()
        self.pub_battery = self.publisher(C.BATTERY)
        self.pub_leak = self.publisher(C.LEAK)
        self.leaking = False
        self.publish(self.pub_leak, leak_msg(False))
        self.coasting = False         # lockstep: an odometry outage, stepped on the wall clock
        self.withheld = 0             # steps whose odometry the outage withheld
        self.odom_encoder = OdometryEncoder(self.frame_ids)
        self.subscribe(C.FORCES, self.on_forces, raw=True, latest=not self.lockstep)
        self.mission_state = ""
        self.subscribe(C.MISSION_STATE, self.on_mission_state)
        self.rounds = None
        if self.lockstep and p["lockstep_round_s"] > 0.0:
            from .lockstep import Rounds
            round_ns = int(round(p["lockstep_round_s"] * NS / self.step_ns)) * self.step_ns
            if round_ns <= 0:
                raise ParameterError("lockstep_round_s: shorter than half a step")
            try:
                self.rounds = Rounds(self, round_ns, [n.strip() for n in
                                                      p["lockstep_participants"].split(",")
                                                      if n.strip()])
            except ValueError as exc:
                raise ParameterError(str(exc)) from None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if p["real_time"]:
            self.create_timer(p["step_s"], self.on_real_time_tick, clock=steady)
        else:
            self.create_timer(0.05, self.on_wall_tick, clock=steady)

    # ----------------------------------------------------------------- stepping
    @property
    def t_ns(self) -> int:
        return self.k * self.step_ns

    def fire_faults(self) -> None:
        """The scenario's thruster faults due at this step: the plant fails from this step on,
        and a reported one goes out on /thrusters/health before the step's odometry (so the
        allocator knows it when it allocates the step's wrench, as in the in-process loop)."""
        due = self.faults.due(self.t_ns)
        for fault in due:
            FaultSchedule.apply(fault, self.model)
            self.fired.append((self.t_ns / NS, describe(fault)))
            self.get_logger().warning(describe(fault))
        if any(f.reported for f in due):
            self.publish(self.pub_health, health_msg(self.t_ns, self.get_name(),
                                                     self.faults.reported))

    def publish_sensors(self) -> None:
        """The scenario's leak (latched, when it starts) and the battery (every second)."""
        t = self.t_ns
        if not self.leaking and self.sensor_faults.leak(t / NS):
            self.leaking = True
            self.get_logger().warning(f"leak: water in the hull at t = {t / NS:.2f} s")
            self.publish(self.pub_leak, leak_msg(True))
        if t % BATTERY_PERIOD_NS < self.step_ns:
            self.publish(self.pub_battery, battery_msg(t, self.battery.percent(t / NS),
                                                       self.battery.voltage(t / NS)))

    def publish_state(self) -> None:
        self.fire_faults()
        self.publish_sensors()
        t = self.t_ns
        if self.k % self.clock_every == 0:
            if self.lockstep:
                self.publish(self.pub_clock, clock_msg(t))
            else:
                # Real time: /clock after the step's answer (or with the next step), so that
                # its six readers do not wake up together with the control chain.
                self.clock_due = t
        if self.sensor_faults.odometry_out(t / NS):
            # no odometry (the estimator stopped): the plant goes on with the forces it has,
            # paced by the wall clock in lockstep (nothing answers a step that was not sent)
            if not self.coasting:
                self.get_logger().warning(f"odometry outage from t = {t / NS:.2f} s")
            self.coasting = self.lockstep
            self.waiting = False
            self.withheld += 1
            return
        if self.coasting:
            self.coasting = False
            self.waiting = True
            self.wait_since = time.monotonic()
        x = self.model.x
        self.last_sent_ns = t
        self.sent_wall = time.perf_counter_ns()
        self.odometry_times.add(t, self.sent_wall)
        self.publish(self.pub_odom, self.odom_encoder.encode(t, x[:6], x[6:12]))
        if self.rounds is not None:
            self.rounds.begin(t)            # the chain answers once the round is over

    def publish_due_clock(self) -> None:
        if self.clock_due is not None:
            self.publish(self.pub_clock, clock_msg(self.clock_due))
            self.clock_due = None

    def advance(self) -> None:
        """Integrate the plant over one step with the held forces ``self.f``."""
        for _ in range(self.p["substeps"]):
            self.model.step(self.f, self.sub_dt)
        self.k += 1
        if self.goal is not None and self.t_arrived_ns is None:
            x = self.model.x
            if math.hypot(x[0] - self.goal[0], x[1] - self.goal[1]) <= self.p["arrival_radius_m"]:
                self.t_arrived_ns = self.t_ns
        if self.k >= self.n_steps:
            self.finish("end of the scenario's duration")
        elif self.t_arrived_ns is not None and self.t_ns >= self.t_arrived_ns + self.settle * NS:
            if self.mission:
                self.finish(f"the mission ended ({self.mission_state}) at t = "
                            f"{self.t_arrived_ns / NS:.2f} s")
            else:
                self.finish(f"at the last waypoint since t = {self.t_arrived_ns / NS:.2f} s")

    def on_mission_state(self, msg) -> None:
        """A mission run ends settle_s after the mission does (with lockstep rounds the state
        comes within the round of its step; without them it arrives asynchronously to the
        lockstep, so the run's length may vary by a step or two)."""
        state = self.decode("mission state", mission_state_from_msg, msg)
        if state is not None:
            self.mission_state = state
            if self.t_arrived_ns is None and (state == "MissionComplete"
                                              or state.startswith("MissionFailed")):
                self.t_arrived_ns = self.t_ns
        if self.rounds is not None:
            self.rounds.check()             # (a count the round may wait for)

    def finish(self, why: str) -> None:
        if self.done:
            return
        if self.lag_ns and self.recorder_ns < self.last_sent_ns:
            self.wait_for_recorder(self.last_sent_ns)    # it has everything sent, then stop
        self.done = True
        self.get_logger().info(f"{why}: stopped at t = {self.t_ns / NS:.2f} s after "
                               f"{self.k} steps")

    def on_recorder_progress(self, msg) -> None:
        """The recorder has written everything up to ``msg``'s time."""
        self.recorder_ns = max(self.recorder_ns, stamp_ns(msg.clock))

    def wait_for_recorder(self, t_ns: int) -> bool:
        """Lockstep flow control: block, inside this callback, until the recorder has written up
        to sim time ``t_ns``, taking its /recorder/progress straight from the subscription
        (not through the executor: nothing else in this process runs meanwhile, so the order in
        which composed nodes see their messages and timers is that of a run without the wait,
        and the recorder, a process of its own, gets the CPU). At most stall_timeout_s; False
        (and the run fails, naming the recorder) if it made no progress for that long."""
        sub = self.progress_sub
        if sub is None:                 # (served in-process: never behind)
            return True
        self.holds += 1
        t0 = last = time.monotonic()
        timeout = self.p["stall_timeout_s"]
        while self.recorder_ns < t_ns:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            now = time.monotonic()
            if taken is not None:
                before = self.recorder_ns
                self.recorder_ns = max(self.recorder_ns, stamp_ns(taken[0].clock))
                if self.recorder_ns > before:
                    last = now
                continue
            if now - last > timeout:
                self.held_s += now - t0
                self.fail(f"lockstep stalled at t = {self.t_ns / NS:.2f} s: the recorder "
                          f"reported no progress for {timeout:g} s (it has written up to "
                          f"t = {self.recorder_ns / NS:.2f} s)")
                return False
            time.sleep(0.002)
        self.held_s += time.monotonic() - t0
        return True

    def diagnostics_stamp_ns(self) -> int:
        """Sim time: this node is the clock and runs on the wall clock itself; a wall-time stamp
        in a SIL bag would move the recorder's log time (it follows the stamps) into 2026."""
        return self.t_ns

    def missing(self) -> list[str]:
        """What the graph still lacks: ``topic (have/want)`` for each short topic."""
        out = []
        for t, want in self.wanted.items():
            have = self.count_subscribers(self.resolve_topic_name(C.topic(t).ros_name))
            if have < want:
                out.append(f"{t} ({have}/{want} subscribers)")
        if self.wanted and self.count_publishers(self.resolve_topic_name(C.FORCES.ros_name)) < 1:
            out.append(f"{C.FORCES.name} (no publisher)")
        return out

    def ready(self, now: float) -> bool:
        if self.seen_complete is None:
            if self.missing():
                return False
            self.seen_complete = now
        return now - self.seen_complete >= (self.p["startup_settle_s"] if self.wanted else 0.0)

    def wait_for_graph(self, now: float) -> None:
        if self.ready(now):
            self.started = True
            self.wall0 = self.wait_since = self.last_send = now
            self.waiting = self.lockstep
            self.publish_state()
        elif now - self.wall0 > self.p["startup_timeout_s"]:
            self.fail(f"the graph did not come up within {self.p['startup_timeout_s']:g} s; "
                      f"missing: {', '.join(self.missing())}")

    def on_wall_tick(self) -> None:
        """Lockstep: start the run once the graph is there, then watch for a stall; during an
        odometry outage, step the plant at real time."""
        now = time.monotonic()
        if self.coasting and not self.done:
            for _ in range(max(1, int(round(0.05 * NS / self.step_ns)))):
                self.advance()
                if self.done:
                    break
                self.publish_state()
                if not self.coasting:
                    break
        if not self.started:
            self.wait_for_graph(now)
        elif self.waiting and self.k == 0 and self.first_answer is not None:
            if now - self.first_answer >= self.p["first_step_settle_s"]:
                self.wall0 = self.wait_since = now        # the run proper starts here
                self.step_and_publish()
        elif (self.waiting and self.k == 0 and not self.done
              and now - self.last_send >= self.p["resend_period_s"]):
            self.resends += 1                              # no answer yet: the first message
            self.last_send = now                           # may have been lost in discovery
            self.publish_state()
        if self.waiting and now - self.wait_since > self.p["stall_timeout_s"] \
                and not self.waiting_for_respawn(now):
            self.stalled = f"lockstep stalled at t = {self.t_ns / NS:.2f} s"
            why = f"no thruster forces within {self.p['stall_timeout_s']:g} s"
            if self.rounds is not None and self.rounds.active is not None:
                t, phase = self.rounds.active
                self.stalled += (f" in the supervisor's round, waiting for "
                                 f"{self.rounds.waiting_for(t, phase)}")
                why = f"the round did not end within {self.p['stall_timeout_s']:g} s"
            self.fail(f"{self.stalled}: {why}")
        self.report(now)

    def waiting_for_respawn(self, now: float) -> bool:
        """Whether a stalled-looking round waits for a participant being started again: its
        process is gone (vortex-sil respawns a supervisor node that dies, or ends the run), for
        at most startup_timeout_s; or a new one reported less than stall_timeout_s ago (its
        discovery is part of its first round)."""
        r = self.rounds
        if r is None or r.active is None:
            return False
        if now - r.restart_wall <= self.p["stall_timeout_s"]:
            return True
        gone = r.gone(now)
        if any(now - since <= self.p["startup_timeout_s"] for since in gone.values()):
            return True
        if gone:
            self.get_logger().error(
                f"lockstep rounds: {', '.join(gone)} gone and not started again within "
                f"{self.p['startup_timeout_s']:g} s")
        return False

    def on_real_time_tick(self) -> None:
        """Real time: one step per timer period with the latest forces."""
        now = time.monotonic()
        if self.done:
            return
        if not self.started:
            self.wait_for_graph(now)
            return
        self.publish_due_clock()           # its answer did not come in time
        self.advance()
        if not self.done:
            self.publish_state()
        self.report(now)

    def on_forces(self, msg) -> None:
        f = self.decode("thruster forces", forces_from_cdr, msg, self.m)
        if f is None:
            return
        if self.sent_wall is not None:
            if self.t_ns >= NS:               # steady state: not the start-up of the graph
                self.latency_us.add((time.perf_counter_ns() - self.sent_wall) / 1e3)
            self.sent_wall = None
        self.f = f
        self.publish_due_clock()
        if not self.lockstep or self.done:
            return
        if not self.waiting:
            self.unsolicited += 1
            return
        if self.k == 0:
            # The first step may have been sent more than once: keep its (identical) answers
            # coming for first_step_settle_s, then go on from the wall timer.
            if self.first_answer is None:
                self.first_answer = time.monotonic()
            return
        self.step_and_publish()

    def step_and_publish(self) -> None:
        self.advance()
        if self.done:
            self.waiting = False
            return
        if self.lag_ns and self.t_ns - self.recorder_ns > self.lag_ns:
            # the recorder is behind: let it catch up to half the lag before the next step
            if not self.wait_for_recorder(self.t_ns - self.lag_ns // 2):
                self.waiting = False
                return
        self.wait_since = time.monotonic()
        self.publish_state()

    def fail(self, why: str) -> None:
        self.get_logger().error(why)
        self.exit_code = EXIT_STALLED
        self.done = True

    def report(self, now: float) -> None:
        if self.p["progress"] and now - self.last_progress >= 5.0:
            self.last_progress = now
            t = self.t_ns / NS
            total = "" if math.isinf(self.n_steps) else f" / {self.n_steps * self.step_ns / NS:g}"
            print(f"simulator: t = {t:.1f}{total} s, {t / max(now - self.wall0, 1e-9):.1f}x real "
                  f"time", flush=True)

    # ----------------------------------------------------------------- results
    def stats(self) -> dict:
        out = super().stats()
        wall = time.monotonic() - self.wall0
        out.update(steps=self.k, sim_time_s=self.t_ns / NS, wall_time_s=wall,
                   real_time_factor=(self.t_ns / NS) / wall if wall > 0 else None,
                   unsolicited_forces=self.unsolicited, first_step_resends=self.resends,
                   recorder_holds=self.holds, recorder_wait_s=self.held_s,
                   stalled=self.stalled,
                   last_sent_ns=self.last_sent_ns if self.started else None,
                   mission_state=self.mission_state, thruster_faults=self.fired,
                   steps_without_odometry=self.withheld)
        if self.rounds is not None:
            out.update(self.rounds.stats())
        if self.latency_us.count:
            out["odometry_times"] = self.odometry_times.pairs()
            out["latency_us"] = self.latency_us.summary()
        return out


def main(args=None) -> int:
    """Console script ``vortex-simulator``."""
    return run_node(SimulatorNode, "vortex-simulator", args)
