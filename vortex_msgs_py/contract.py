"""The topic contract of the graph: names, message types, QoS, frames, rates and who talks.

Every node, the recorder, the replay tool, the launch file and docs/topics.md's topic table read
this one table; nothing else spells a topic name. The names are relative to the node's
namespace (``odometry``), so the graph runs under any (``-r __ns:=/manta``, a launch file's
``namespace``, ``vortex-sil --namespace``); only ROS's graph-wide ``/clock`` and
``/diagnostics`` are absolute. World frame
``odom`` is NED, body frame ``base_link`` is FRD (the defaults of the nodes' ``world_frame`` and
``body_frame`` parameters).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import cached_property

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from vortex_common.config import MAX_POSITION_M as _MAX_POSITION_M
from vortex_common.control_modes import ControlMode, ModeRequest

#: World frame: north-east-down, origin at the start of the mission.
FRAME_WORLD = "odom"
#: Body frame: forward-right-down, at the centre of origin CO of the vehicle.
FRAME_BODY = "base_link"


@dataclass(frozen=True)
class Frames:
    """The frame ids messages carry and inputs must carry (node parameters ``world_frame`` and
    ``body_frame``: a site whose estimator says ``map``/``manta/base_link`` sets them); every
    codec takes them, defaulting to :data:`DEFAULT_FRAMES`. world : NED frame of poses,
    waypoints, paths, detections; body : FRD frame of twists, wrenches, bearings."""

    world: str = FRAME_WORLD
    body: str = FRAME_BODY


DEFAULT_FRAMES = Frames()

#: Depth of the writer and reader queues of streamed topics. Reliable KEEP_LAST: a reader (the
#: recorder) may fall this many messages behind before anything is lost; at 50 Hz and 30x real
#: time that is more than half a second of wall time.
STREAM_DEPTH = 1000
#: How far (sim time) a recorder may fall behind a lockstep simulator before the simulator
#: waits for it (until it is within half of it) [s]: 5 s is 250 messages of a 50 Hz stream, a
#: quarter of a queue, leaving room for the repairs (100 ms heartbeats, config/fastdds.xml) of
#: what a loaded reader missed (a larger lag leaves no room for them under load).
RECORDER_LAG_S = 5.0

#: Streams (odometry, references, commands): reliable, volatile, deep queue.
QOS_STREAM = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: State (waypoints, path, control mode): the last value is kept for late joiners
#: (discovery can take seconds and messages sent right after matching can be lost:
#: docs/design.md, "rclpy and Fast DDS").
QOS_STATE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: State whose every change matters (modes, the mission's state): as QOS_STATE, but the writer
#: keeps its last 100 changes, so that a reader (the recorder) that falls behind a burst of
#: changes still gets each one (with depth 1 a change not yet acknowledged is replaced by the
#: next, and the bag misses it). A late joiner gets
#: them all, in order, and ends on the latest.
QOS_STATE_LOG = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A reader of a state topic that must not miss a change (the recorder): transient local too,
#: deeper so that several quick changes all arrive.
QOS_STATE_READER = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A control-chain input on the robot (``pairing: newest``): only the newest sample is kept
#: and nothing is repaired (best effort hears reliable publishers too). A node that stalled
#: finds one fresh message, not a backlog, and a lost sample never holds back the ones after
#: it (a reliable reader delivers in order and waits for the writer's next heartbeat, up to
#: 3 s, before handing over anything newer: seconds of zero thrust after a stall).
QOS_LATEST = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)

#: A sensor-like input of a node that runs on the vehicle (perception, an estimator's
#: odometry): the sensor-data profile, as vortex-auv's ``sensor_data_profile``: best effort,
#: which hears reliable and best-effort publishers alike (a reliable reader hears only reliable
#: ones), a short queue. Lockstep SIL makes these reliable through the QoS overrides.
QOS_SENSOR = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
#: A second reader of an operator's state topic (kill switch, operation mode): volatile, so it
#: also hears a volatile publisher (``ros2 topic pub``, vortex-auv's operation mode manager),
#: which the transient-local reader does not match; the transient-local one gets the latched
#: value of a latching publisher. A sample heard by both is taken twice (they are states).
QOS_STATE_VOLATILE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)

#: What a message may carry: a finite value beyond these is refused like NaN (a pose of 1e300 m
#: is no measurement, and the maths after it overflows). Wrenches and thruster forces have no
#: bound here: any finite value is saturated, which is the physics (allocation, thrusters).
#: Positions in odom, waypoints, depths [m] (defined with the files' checks):
MAX_POSITION_M = _MAX_POSITION_M
#: Body velocities [m/s] and angular rates [rad/s] of the odometry:
MAX_VELOCITY = 100.0
#: Any entry of the guidance reference or of the C3 path's coefficients:
MAX_REFERENCE = 1e9


@dataclass(frozen=True)
class Topic:
    """One row of the contract.

    ros_name : the name the nodes use, relative to their namespace (``odometry``: under
    ``-r __ns:=/manta`` it is ``/manta/odometry``), absolute only for the graph-wide topics of
    ROS itself (``/clock``); :attr:`name` is its name in the root namespace, the contract's key
    (stats, the bus, docs/topics.md, bags read back: :func:`key_of`); type_name : ``pkg/msg/Name``;
    qos : the publisher's QoS (and
    the subscribers' unless noted); rate, frame, units, content : documentation (docs/topics.md
    is generated from these); publisher, subscribers : node names (see :data:`NODES`); a topic
    with several publishers at once lists them separated by ", "; stand_ins : nodes that
    publish the topic instead of ``publisher`` in graphs without it (the waypoint source stands
    in for the supervisor when a scenario gives a fixed route).
    """

    ros_name: str
    type_name: str
    qos: QoSProfile
    rate: str
    frame: str
    units: str
    content: str
    publisher: str
    subscribers: tuple[str, ...]
    stand_ins: tuple[str, ...] = ()

    @cached_property
    def name(self) -> str:
        """The name in the root namespace (``/odometry``): the contract's key for this topic."""
        return self.ros_name if self.ros_name.startswith("/") else "/" + self.ros_name

    @property
    def is_global(self) -> bool:
        """Whether the name is absolute (the same under every namespace: ``/clock``)."""
        return self.ros_name.startswith("/")

    def resolve(self, namespace: str = "/") -> str:
        """The topic's full name for a node in ``namespace`` (``/manta`` -> ``/manta/odometry``;
        no remapping applied)."""
        if self.is_global:
            return self.ros_name
        return f"{namespace.rstrip('/')}/{self.ros_name}"

    @cached_property
    def publishers(self) -> tuple[str, ...]:
        """The nodes that publish the topic together (most topics have one)."""
        return tuple(p.strip() for p in self.publisher.split(","))

    @property
    def any_publishers(self) -> tuple[str, ...]:
        """Every node that may publish the topic: the publishers and their stand-ins."""
        return (*self.publishers, *self.stand_ins)

    @property
    def msg_type(self) -> type:
        """The Python message class (imported on first use)."""
        pkg, _, cls = self.type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.msg"), cls)

    @cached_property
    def is_state(self) -> bool:
        """Whether late joiners get the last message (transient local)."""
        return self.qos.durability == DurabilityPolicy.TRANSIENT_LOCAL


CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", QOS_STREAM,
              "10 Hz of sim time (simulator clock_period_s)", "-", "s",
              "simulation time; every node with use_sim_time takes it", "simulator",
              ("guidance", "controller", "thrust_allocator", "path_generator", "waypoint_source",
               "mission_manager", "risk_manager", "control_mode_manager", "perception",
               "recorder"))
ODOMETRY = Topic("odometry", "nav_msgs/msg/Odometry", QOS_STREAM, "50 Hz", "odom / base_link",
                 "m, rad; m/s, rad/s",
                 "pose eta in odom (NED, quaternion of R_z R_y R_x (4.4)); twist nu in base_link "
                 "(body u v w p q r)", "simulator", ("guidance", "controller", "thrust_allocator",
                                                     "mission_manager", "risk_manager",
                                                     "perception", "recorder"))
WAYPOINTS = Topic("guidance/waypoints", "nav_msgs/msg/Path", QOS_STATE_LOG, "on change (latched)",
                  "odom", "m", "the active waypoint list; pose.position.z is the commanded depth; "
                  "a list that extends the last one grows the path (stepwise), any other starts "
                  "a new one", "mission_manager", ("path_generator", "recorder"),
                  stand_ins=("waypoint_source",))
PATH = Topic("guidance/path", "nav_msgs/msg/Path", QOS_STATE, "when the path grows (latched)",
             "odom", "m, rad", "the generated C3 path, densely sampled, heading psi_d as "
             "orientation (for display)", "path_generator", ("recorder",))
SEGMENTS = Topic("guidance/segments", "std_msgs/msg/Float64MultiArray", QOS_STATE,
                 "when the path grows (latched)", "odom", "m",
                 "the C3 path (6.1)-(6.3): [generation, lambda, z_d], the waypoints, and each "
                 "segment's 8x2 coefficients, row-major (layout dims give the sizes)",
                 "path_generator", ("guidance", "mission_manager", "recorder"))
REFERENCE = Topic("guidance/reference", "sensor_msgs/msg/JointState", QOS_STREAM,
                  "50 Hz (one per odometry)", "odom", "see names",
                  "controller input (6.9): eta_d, eta_d^s, eta_d^s2, v_s, v_s^s, v_s^t, s_dot, "
                  "z_d, s, u_d, omega as named positions; stamp = the odometry it answers (the "
                  "controller takes the state from /odometry; older bags, whose references "
                  "carried the state after these, still read)",
                  "guidance", ("controller", "recorder"))
PATH_STATUS = Topic("guidance/status", "std_msgs/msg/String", QOS_STATE, "on change (latched)",
                    "-", "-", "FOLLOWING while the path variable moves along the path, FINISHED "
                    "once the reference is at the last waypoint (s = n)", "guidance",
                    ("waypoint_source", "recorder"))
REFERENCE_POSE = Topic("guidance/reference_pose", "geometry_msgs/msg/PoseStamped", QOS_STREAM,
                       "10 Hz of odometry time (guidance reference_pose_period_s): the first "
                       "reference in each period", "odom", "m, rad",
                       "eta_d = (x_d, y_d, z_d, psi_d) for display (every reference carries "
                       "them at 50 Hz)",
                       "guidance", ("recorder",))
CONTROL_MODE = Topic("supervisor/control_mode", "std_msgs/msg/String", QOS_STATE_LOG,
                     "on change (latched)", "-", "-", "MANEUVER, DP or RISK_DP (Fig. 5.4)",
                     "control_mode_manager", ("guidance", "recorder"),
                     stand_ins=("waypoint_source",))
MODE_REQUEST = Topic("supervisor/mode_request", "std_msgs/msg/String", QOS_STATE_LOG,
                     "on change (latched)", "-", "-", "the control mode the mission asks for: "
                     "MANEUVER or DP (a risk overrides it), or EVADE (DP to the setpoint out of "
                     "an obstacle's way, also during a risk)", "mission_manager",
                     ("control_mode_manager", "recorder"))
RISK_STATE = Topic("supervisor/risk_state", "std_msgs/msg/String", QOS_STATE_LOG,
                   "on change (latched)", "-", "-", "NormalOperation or RiskHandling (Fig. 5.3): "
                   "an obstacle closer than 2 m within +-20 deg of the surge axis",
                   "risk_manager", ("mission_manager", "control_mode_manager", "recorder"))
MISSION_STATE = Topic("supervisor/mission_state", "std_msgs/msg/String", QOS_STATE_LOG,
                      "on change (latched)", "-", "-", "the mission manager's active state path: "
                      "Idle, Task/CommandState (e.g. EnterGate/FollowPath), Aborting/Hold, "
                      "Aborting/Surface, MissionComplete or 'MissionFailed: <reason>'",
                      "mission_manager", ("simulator", "recorder"))
DP_SETPOINT = Topic("supervisor/dp_setpoint", "geometry_msgs/msg/PoseStamped", QOS_STATE_LOG,
                    "on change (latched)", "odom", "m, rad", "DP setpoint: position, depth "
                    "(position.z, positive down) and heading (yaw); in DP the guidance moves its "
                    "hold reference there through a reference model", "mission_manager",
                    ("guidance", "recorder"))
SPEED = Topic("supervisor/speed", "std_msgs/msg/Float64", QOS_STATE_LOG, "on change (latched)",
              "-", "m/s", "commanded cruise speed (at most the guidance's u_max): the speed "
              "assignment is scaled to it smoothly", "mission_manager", ("guidance", "recorder"))
SEGMENT_TABLE = Topic("supervisor/segment_table", "std_msgs/msg/Float64MultiArray", QOS_STATE_LOG,
                      "when a segment is added or reached (latched)", "odom", "m, m/s, s",
                      "the path planner's past segments, one row each: start_x, start_y, "
                      "target_x, target_y, lambda, speed, t_added, t_reached (NaN until reached)",
                      "mission_manager", ("recorder",))
WRENCH = Topic("control/wrench", "geometry_msgs/msg/WrenchStamped", QOS_STREAM,
               "50 Hz (one per odometry)", "base_link", "N, N m",
               "commanded body wrench tau (after lag compensation); stamp = the odometry",
               "controller", ("thrust_allocator", "recorder"))
CONTROL_STATE = Topic("control/state", "sensor_msgs/msg/JointState", QOS_STREAM,
                      "50 Hz (one per wrench)", "-", "see names",
                      "controller internals for studies: z1, z2 (6.15, 6.17), xi (6.21), depth "
                      "reference model z_d, z_d_dot, z_d_ddot; stamp = the odometry",
                      "controller", ("recorder",))
FORCES = Topic("thrusters/forces", "std_msgs/msg/Float64MultiArray", QOS_STREAM,
               "50 Hz (one per wrench; zeros at 10 Hz while the watchdog holds)", "-", "N",
               "8 thruster forces, column order of the thruster matrix T",
               "thrust_allocator", ("simulator", "thruster_interface", "recorder"))
HEALTH = Topic("thrusters/health", "diagnostic_msgs/msg/DiagnosticArray", QOS_STATE,
               "on change (latched)", "-", "factor 0..1",
               "one source's full report: status j '<source>: thruster j', level OK (factor 1), "
               "WARN (derated: 0 < factor < 1, its force bounds scaled) or ERROR (failed: 0), "
               "value 'factor'. The simulator reports the scenario's faults, the allocator's "
               "failure detector what it finds; the allocator uses the smallest factor any "
               "source reports and reconfigures at once (the controller too, for its lead "
               "filter's model of what the thrusters attain)",
               "simulator, thrust_allocator", ("thrust_allocator", "controller", "mission_manager",
                                               "recorder"))
PWM = Topic("thrusters/pwm", "std_msgs/msg/UInt16MultiArray", QOS_STREAM,
            "one per forces message; neutral at 10 Hz while killed or the watchdog holds", "-",
            "us", "8 ESC pulse widths in ESC channel order (vehicle.yaml thrusters.interface."
            "esc_channel) from the T200 curve at the supply voltage; 1500 = neutral",
            "thruster_interface", ("recorder",))
KILL_SWITCH = Topic("control/kill_switch", "std_msgs/msg/Bool", QOS_STATE,
                    "on change (latched)", "-", "-",
                    "true: thrusters off now, until false: the allocator commands zero forces "
                    "at once and holds them through valid wrenches, the controller and the "
                    "mission pause, the guidance stops its reference on the path (as in "
                    "RISK_DP), the thruster interface sends neutral pulses (Vortex's "
                    "`killswitch`)", "operator",
                    ("guidance", "thrust_allocator", "controller", "mission_manager",
                     "thruster_interface", "recorder"))
OPERATION_MODE = Topic("control/operation_mode", "std_msgs/msg/UInt8", QOS_STATE,
                       "on change (latched)", "-", "-",
                       "who drives: 1 AUTONOMOUS (the stack), 2 MANUAL (an operator's tool "
                       "publishes /control/wrench: the controller stops commanding, the mission "
                       "pauses; also before any message, the robot's safe start: SIL starts "
                       "AUTONOMOUS), 0 OFF (as the kill switch); the values "
                       "of vortex_msgs/OperationMode (AUTONOMOUS 1, MANUAL 2), OFF = 0 ours; "
                       "anything else is rejected and taken as OFF", "operator",
                       ("guidance", "thrust_allocator", "controller", "mission_manager",
                        "recorder"))

START_SWITCH = Topic("supervisor/start_switch", "std_msgs/msg/Bool", QOS_STATE,
                     "on change (latched)", "-", "-",
                     "the start switch (a RoboSub vehicle's magnetic switch): true asks an idle "
                     "mission to start, after the mission manager's start_countdown_s (as the "
                     "start service does); false during the countdown cancels it", "operator",
                     ("mission_manager", "recorder"))

# The vehicle's health the supervisor acts on (vortex_supervisor/health.py, docs/health.md): the
# power board's battery and the leak sensor (in SIL the simulator, from the scenario's
# leak_at_s and battery), and the risk manager's heartbeat.
BATTERY = Topic("power/battery", "sensor_msgs/msg/BatteryState", QOS_STREAM,
                "2 Hz of sim time (SIL)", "-", "V; 0..1",
                "the main battery: voltage and percentage (state of charge, 0..1; NaN: not "
                "measured); the mission's health section says what a low one does",
                "simulator", ("mission_manager", "recorder"))
LEAK = Topic("sensors/leak", "std_msgs/msg/Bool", QOS_STATE, "on change (latched)", "-", "-",
             "true: the leak sensor reports water in the hull (the mission's response: "
             "surface at once, by default)", "simulator", ("mission_manager", "recorder"))
RISK_HEARTBEAT = Topic("supervisor/risk_heartbeat", "rosgraph_msgs/msg/Clock", QOS_STREAM,
                       "each obstacles frame the risk manager takes, at most every 0.2 s of "
                       "its stamps", "-", "s",
                       "the stamp of the newest obstacles frame the risk manager answered: a "
                       "risk manager not heard for the mission's risk_manager_silent.after_s "
                       "(control-mode manager: risk_timeout_s) counts as a risk",
                       "risk_manager", ("mission_manager", "control_mode_manager", "recorder"))

# Simulated perception (vortex_sim/perception_node.py). In SIL the emulator publishes what the
# vehicle's perception publishes on the robot; the supervisor cannot tell them apart.
_CAMERA_RATE = ("10 Hz of sim time (perception camera_rate_hz): at each odometry whose stamp is "
                "a multiple of the camera period")
_CAMERA_NOTE = ("; empty when the cameras looked and saw nothing; stamp = the odometry it was "
                "seen from")


def _class_topic(cls: str, what: str) -> Topic:
    return Topic(f"perception/{cls}", "geometry_msgs/msg/PoseArray", QOS_STREAM, _CAMERA_RATE,
                 "odom", "m; yaw quaternion", what + _CAMERA_NOTE, "perception",
                 ("mission_manager", "recorder"))


PERCEPTION_GATE = _class_topic("gate", "one pose per gate post seen (the two orange legs and "
                               "the divider; the middle one is the divider), at mid-height of "
                               "the legs; yaw: the gate's normal pointing away from the vehicle")
PERCEPTION_PATH_MARKER = _class_topic("path_marker", "one pose per path marker seen: the bend "
                                      "between its sections; yaw: the second section's direction "
                                      "(where to go next)")
PERCEPTION_BUOY = _class_topic("buoy", "one pose per buoy seen: its centre; yaw: the normal of "
                               "the face the vehicle sees, pointing away from the vehicle (the "
                               "three-sided buoy turns, so its yaw changes)")
PERCEPTION_BIN = _class_topic("bin", "one pose per bin seen: the centre of its opening; yaw: the "
                              "long axis of the bins' frame; the open bin first")
PERCEPTION_TORPEDO_BOARD = _class_topic("torpedo_board", "the torpedo board's centre; yaw: its "
                                        "normal pointing away from the vehicle")
PERCEPTION_OCTAGON = _class_topic("octagon", "the octagon's centre at the surface (z = 0); yaw 0")
#: The class topics, by the class names of vortex_sim.world.CLASSES.
PERCEPTION_CLASSES: dict[str, Topic] = {
    "gate": PERCEPTION_GATE, "path_marker": PERCEPTION_PATH_MARKER, "buoy": PERCEPTION_BUOY,
    "bin": PERCEPTION_BIN, "torpedo_board": PERCEPTION_TORPEDO_BOARD,
    "octagon": PERCEPTION_OCTAGON}
PERCEPTION_OBSTACLES = Topic(
    "perception/obstacles", "geometry_msgs/msg/PoseArray", QOS_STREAM, _CAMERA_RATE, "odom",
    "m; yaw quaternion", "the centre of every dynamic obstacle inside the front camera's zone "
    "(position incl. depth; yaw of its velocity): the risk manager's input" + _CAMERA_NOTE,
    "perception", ("mission_manager", "risk_manager", "recorder"))
PINGER = Topic(
    "perception/pinger", "sensor_msgs/msg/JointState", QOS_STREAM, _CAMERA_RATE,
    "base_link", "unit vector; Hz", "direction from the vehicle towards the active pinger "
    "(elevation included) and that pinger's frequency: entries x, y, z, frequency_hz; nothing "
    "when no pinger has the selected frequency; stamp = the odometry",
    "perception", ("mission_manager", "recorder"))
PINGER_FREQUENCY = Topic(
    "perception/pinger_frequency", "std_msgs/msg/Float64", QOS_STATE_LOG, "on change (latched)", "-",
    "Hz", "frequency of the pinger to listen to; before any, the perception node's "
    "pinger_frequency_hz (default: the world's first pinger)", "mission_manager",
    ("perception", "recorder"))
WORLD_MODEL = Topic(
    "world_model/tracks", "visualization_msgs/msg/MarkerArray", QOS_STREAM, "2 Hz", "odom",
    "m", "the mission manager's world model: one sphere per track (ns = class, id = track id) "
    "at its estimate, 4 sigma across (95 %), opaque when confirmed, faint while tentative; text "
    "= 'confirmed'/'tentative' and its detections", "mission_manager", ("recorder",))
WORLD_OBSTACLES = Topic(
    "world/obstacles", "geometry_msgs/msg/PoseArray", QOS_STREAM, _CAMERA_RATE, "odom",
    "m; yaw quaternion", "ground truth (SIL): the centre of every dynamic obstacle, seen or not; "
    "yaw of its velocity", "perception", ("recorder",))
WORLD_MARKERS = Topic(
    "world/markers", "visualization_msgs/msg/MarkerArray", QOS_STATE, "once (latched)", "odom",
    "m", "ground truth (SIL) for display: every object with its shape and colour, the pingers, "
    "the basin outline at the surface and the bottom, the dock", "perception", ("recorder",))

#: Every node's health, as diagnostic_updater publishes it: kept for late joiners (a recorder that
#: matches after a node's first reports still gets them).
QOS_DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The nodes that report on /diagnostics (every node of the graph but the recorder, which
#: records them; vortex_msgs_py/graph.py's NODES, checked by a test).
DIAGNOSING_NODES = ("waypoint_source", "mission_manager", "risk_manager", "control_mode_manager",
                    "path_generator", "guidance", "controller", "thrust_allocator",
                    "thruster_interface", "perception", "simulator")
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", QOS_DIAGNOSTICS,
                    "1 Hz per node (wall time)", "-", "-",
                    "one status per node, name = its full name (/manta/controller): level OK, "
                    "WARN or ERROR with the reason (stale input, rejected input, watchdog "
                    "holding, kill switch, saturation share, ...); values: counters since the "
                    "start (published, received, rejected per topic), loop time p50/p99/max of "
                    "the last period [us], and the node's own",
                    ", ".join(DIAGNOSING_NODES), ("recorder",))

RECORDER_PROGRESS = Topic("recorder/progress", "rosgraph_msgs/msg/Clock", QOS_STREAM,
                          "every 0.25 s of sim time, and when it stops (SIL only)", "-", "s",
                          "the sim time of the newest message the recorder has written: a "
                          "lockstep simulator waits for a recorder more than recorder_lag_s "
                          "behind, so that no queue overflows and nothing is lost",
                          "recorder", ("simulator",))

#: The contract, in the order of the docs/topics.md table.
TOPICS: tuple[Topic, ...] = (CLOCK, ODOMETRY, WAYPOINTS, PATH, SEGMENTS, REFERENCE,
                             REFERENCE_POSE, PATH_STATUS, CONTROL_MODE, MODE_REQUEST, RISK_STATE,
                             RISK_HEARTBEAT, MISSION_STATE, DP_SETPOINT, SPEED, SEGMENT_TABLE, WRENCH,
                             CONTROL_STATE, FORCES, HEALTH, PWM, KILL_SWITCH, OPERATION_MODE,
                             START_SWITCH, BATTERY, LEAK, *PERCEPTION_CLASSES.values(), PERCEPTION_OBSTACLES,
                             PINGER, PINGER_FREQUENCY, WORLD_MODEL, WORLD_OBSTACLES,
                             WORLD_MARKERS, DIAGNOSTICS,
                             RECORDER_PROGRESS)
TOPICS_BY_NAME: dict[str, Topic] = {t.name: t for t in TOPICS}

# The lockstep rounds of a mission SIL run (vortex_sim/lockstep.py): SIL machinery, not the
# robot's graph, so not in TOPICS (the README table, the recorder, the launch files).
#: The nodes that take part in the rounds: every one that publishes or reads what the
#: supervisor and the perception emulator exchange (vortex_sim.lockstep.COUNTED).
LOCKSTEP_PARTICIPANTS = ("perception", "risk_manager", "mission_manager",
                         "control_mode_manager", "path_generator", "guidance")
#: The ticks are latched, so that a participant that restarts (a respawned mission manager)
#: gets the one under way; each tick's node reports before the next tick is sent.
LOCKSTEP_TICK = Topic("sil/lockstep/tick", "std_msgs/msg/String", QOS_STATE,
                      "up to 3 per round (a round at each multiple of the round period)", "-",
                      "ns", "'<t_ns> <phase>': phase 1 the camera frame, 2 the timers, 3 the "
                      "release of the held odometry t to the guidance", "simulator",
                      ("perception", "mission_manager", "guidance"))
#: One report topic per participant (latched: the simulator needs each one's latest only).
LOCKSTEP_REPORTS: dict[str, Topic] = {
    n: Topic(f"sil/lockstep/{n}", "std_msgs/msg/String", QOS_STATE, "after each counted input "
             "and each phase", "-", "-", "JSON: the node's counts of the counted topics "
             "published and received, its newest odometry stamp, the last phase done", n,
             ("simulator",)) for n in LOCKSTEP_PARTICIPANTS}
LOCKSTEP_TOPICS: tuple[Topic, ...] = (LOCKSTEP_TICK, *LOCKSTEP_REPORTS.values())
LOCKSTEP_BY_NAME: dict[str, Topic] = {t.name: t for t in LOCKSTEP_TOPICS}
_RELATIVE_LONGEST_FIRST = sorted((t for t in TOPICS if not t.is_global),
                                 key=lambda t: -len(t.ros_name))
#: What the recorder records by default: every topic but its own.
RECORDED_TOPICS: tuple[Topic, ...] = tuple(t for t in TOPICS if t.publisher != "recorder")

#: Path states on /guidance/status.
PATH_FOLLOWING, PATH_FINISHED = "FOLLOWING", "FINISHED"
PATH_STATES = (PATH_FOLLOWING, PATH_FINISHED)

#: Control modes on /supervisor/control_mode, and those the mission may request
#: (vortex_common.control_modes defines them).
CONTROL_MODES: tuple[str, ...] = tuple(ControlMode)
MODE_REQUESTS: tuple[str, ...] = tuple(ModeRequest)

#: Operation modes on /control/operation_mode (std_msgs/UInt8): vortex_msgs/OperationMode's
#: AUTONOMOUS = 1 and MANUAL = 2 (a bridge copies the byte), and OFF = 0, the value of a message
#: nobody filled in (their REFERENCE = 3 has no meaning here: rejected, taken as OFF).
OPERATION_OFF, OPERATION_AUTONOMOUS, OPERATION_MANUAL = 0, 1, 2
OPERATION_MODES = {OPERATION_OFF: "OFF", OPERATION_AUTONOMOUS: "AUTONOMOUS",
                   OPERATION_MANUAL: "MANUAL"}

#: Risk states on /supervisor/risk_state.
RISK_NORMAL, RISK_HANDLING = "NormalOperation", "RiskHandling"
RISK_STATES = (RISK_NORMAL, RISK_HANDLING)

#: Services of the mission manager (std_srvs/srv/Trigger), relative to its namespace as the
#: topics are.
SERVICE_START = "supervisor/start"
SERVICE_ABORT = "supervisor/abort"


def key_of(full_name: str) -> str:
    """The contract key (:attr:`Topic.name`) of a topic's full name under any namespace
    (``/manta/odometry`` -> ``/odometry``), as a bag recorded under a namespace names it; a name
    that is no contract topic's is returned as it is."""
    if full_name in TOPICS_BY_NAME:
        return full_name
    for t in _RELATIVE_LONGEST_FIRST:
        if full_name.endswith("/" + t.ros_name):
            return t.name
    return full_name


class AnyNamespace(frozenset):
    """Contract keys that also contain their names under any namespace: pass it as the
    ``topics`` filter of an MCAP reader to read a bag recorded under a namespace like one
    recorded at the root (``"/manta/odometry" in AnyNamespace({"/odometry"})``)."""

    def __contains__(self, full_name: object) -> bool:
        return isinstance(full_name, str) and frozenset.__contains__(self, key_of(full_name))


def check_namespace(namespace: str) -> str:
    """``namespace`` as an absolute ROS namespace (``manta`` -> ``/manta``; ``/`` the root); a
    ValueError saying why it is not one (ROS: tokens of letters, digits and ``_``, not starting
    with a digit, separated by single ``/``)."""
    import re
    ns = namespace if namespace.startswith("/") else "/" + namespace
    if ns != "/" and not re.fullmatch(r"(/[A-Za-z_][A-Za-z0-9_]*)+", ns):
        raise ValueError(f"'{namespace}' is not a ROS namespace (tokens of letters, digits and "
                         "'_', not starting with a digit, separated by '/', e.g. /manta)")
    return ns


def topic(name: str) -> Topic:
    """The contract row of ``name``; a ValueError listing the known topics otherwise."""
    try:
        return TOPICS_BY_NAME[name] if name in TOPICS_BY_NAME else LOCKSTEP_BY_NAME[name]
    except KeyError:
        raise ValueError(f"unknown topic '{name}' (the contract has: "
                         f"{', '.join(TOPICS_BY_NAME)})") from None


def expected_subscribers(nodes, recorded=None) -> dict[str, int]:
    """Subscriptions per topic that a graph of ``nodes`` (names) has once it is up, from the
    contract; the recorder takes only ``recorded`` (topic names; None: every topic)."""
    nodes = set(nodes)
    out = {}
    for t in TOPICS:
        n = sum(1 for s in t.subscribers if s in nodes and s != "recorder")
        if "recorder" in nodes and "recorder" in t.subscribers and (recorded is None
                                                                   or t.name in recorded):
            n += 1
        if n:
            out[t.name] = n
    return out


def format_expected(expected: dict[str, int]) -> str:
    """``topic:count,...`` (the simulator's wait_for_subscribers parameter)."""
    return ",".join(f"{t}:{n}" for t, n in expected.items())


def parse_expected(text: str) -> dict[str, int]:
    """Inverse of :func:`format_expected`; a ValueError naming a malformed entry."""
    out = {}
    for item in (x.strip() for x in text.split(",")):
        if not item:
            continue
        name, sep, count = item.rpartition(":")
        if not sep or not count.isdigit():
            raise ValueError(f"'{item}' is not topic:count")
        topic(name)
        out[name] = int(count)
    return out


def reader_qos(t: Topic) -> QoSProfile:
    """QoS for a subscriber that must see every message of ``t`` (recorder, tests)."""
    return QOS_STATE_READER if t.is_state else QOS_STREAM
