"""The node list of the graph: one row per node, read by vortex-sil, the launch-file generator and
docs/topics.md. Adding a node here is what makes it part of every way of running the stack."""
from __future__ import annotations

import importlib
from dataclasses import dataclass

PACKAGE = "vortex_autonomy"


@dataclass(frozen=True)
class NodeSpec:
    """name : ROS node name (also its section in config/tuning.yaml); executable : console
    script; target : ``module:Class`` of the rclpy node; robot : whether it runs on the vehicle
    (False: SIL only); job : one line for docs/topics.md; sil : whether SIL runs start it (False:
    the vehicle only, e.g. a hardware driver)."""

    name: str
    executable: str
    target: str
    robot: bool
    job: str
    sil: bool = True

    def node_class(self) -> type:
        """Import and return the node class."""
        module, _, cls = self.target.partition(":")
        return getattr(importlib.import_module(module), cls)


#: In start order: the sim last, so that every consumer of /odometry is already there.
NODES: tuple[NodeSpec, ...] = (
    NodeSpec("recorder", "vortex-recorder", "vortex_sim.recorder_node:RecorderNode", True,
             "records the contract topics to MCAP"),
    NodeSpec("waypoint_source", "vortex-waypoint-source",
             "vortex_sim.waypoint_source_node:WaypointSourceNode", False,
             "stands in for the supervisor on a fixed route: waypoints and depth from a "
             "scenario file; control mode MANEUVER, then DP"),
    NodeSpec("mission_manager", "vortex-mission-manager",
             "vortex_supervisor.mission_manager_node:MissionManagerNode", True,
             "the mission file's tasks as a statechart (Fig. 5.2): plans waypoints to what "
             "perception finds, DP setpoints, speed, recovery; start/abort services"),
    NodeSpec("risk_manager", "vortex-risk-manager",
             "vortex_supervisor.risk_manager_node:RiskManagerNode", True,
             "obstacle within 2 m and +-20 deg ahead -> RiskHandling (Fig. 5.3)"),
    NodeSpec("control_mode_manager", "vortex-control-mode-manager",
             "vortex_supervisor.control_mode_manager_node:ControlModeManagerNode", True,
             "MANEUVER / DP / RISK_DP from the mission's request and the risk (Fig. 5.4)"),
    NodeSpec("path_generator", "vortex-path-generator", "vortex_guidance.path_generator_node:PathGeneratorNode",
             True, "waypoints -> stepwise C3 segments (6.1)-(6.3) and a sampled path"),
    NodeSpec("guidance", "vortex-guidance", "vortex_guidance.guidance_node:GuidanceNode", True,
             "path variable s (6.4)-(6.5), speed assignment, references (6.9)"),
    NodeSpec("controller", "vortex-controller", "vortex_control.controller_node:ControllerNode", True,
             "backstepping (6.15)-(6.22), depth and level hold -> body wrench"),
    NodeSpec("thrust_allocator", "vortex-thrust-allocator",
             "vortex_control.thrust_allocator_node:ThrustAllocatorNode", True,
             "wrench -> 8 thruster forces: exact, weighted, prioritised under saturation; "
             "thruster health (reports, failure detector); zero-thrust watchdog"),
    NodeSpec("thruster_interface", "vortex-thruster-interface",
             "vortex_control.thruster_interface_node:ThrusterInterfaceNode", True,
             "forces -> ESC pulse widths (T200 curve at the supply voltage); neutral on kill "
             "switch, watchdog, shutdown (vehicle only, not in SIL)", sil=False),
    NodeSpec("perception", "vortex-perception", "vortex_sim.perception_node:PerceptionNode", False,
             "camera detections, pinger bearing and ground truth of the world (sec. 5.2.1)"),
    NodeSpec("simulator", "vortex-simulator", "vortex_sim.simulator_node:SimulatorNode", False,
             "6-DOF plant (4.9): thruster forces -> odometry and /clock"),
)
NODES_BY_NAME: dict[str, NodeSpec] = {n.name: n for n in NODES}
#: The supervisor of a mission; in a graph that follows a fixed route the waypoint source stands
#: in for all three.
SUPERVISOR = ("mission_manager", "risk_manager", "control_mode_manager")
ROUTE = ("waypoint_source",)
