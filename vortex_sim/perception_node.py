"""rclpy node of the perception emulator (SIL): odometry in; what the cameras see, the pinger's
bearing and the world's ground truth out (:mod:`vortex_sim.perception`).

A camera frame is taken at each odometry whose stamp is a multiple of the camera period (the
first stamp at or after it, should the odometry not fall on it) and stamped like that
odometry, so a SIL bag is the same from run to run. In lockstep SIL, vortex-sil makes it a
participant of the rounds (vortex_sim/lockstep.py): it takes its odometry in phase 1 of each
round, and the simulator waits for what it publishes to be taken.
"""
from __future__ import annotations

from vortex_common.cameras import CameraZones, camera_param_rows
from vortex_msgs_py import contract as C
from vortex_msgs_py.cdr import odometry_from_cdr
from vortex_msgs_py.convert import (bearing_msg, frequency_from_msg, marker_array_msg,
                                    pose_array_msg)
from vortex_msgs_py.node import FRAME_PARAMS, VortexNode
from vortex_msgs_py.parameters import Param, ParameterError
from vortex_msgs_py.runtime import run_node

from .perception import REALISM_NUMBERS, Perception, Realism, parse_dropouts
from .scenario import load_scenario
from .world import CLASSES
from .world_file import load_world

NS = 1_000_000_000

PERCEPTION_PARAMS = (
    Param("world_file", "robosub_2019", "world file (a path, or a name in config/worlds/)"),
    Param("scenario_file", "", "a scenario whose world (with the scenario's own obstacles) is "
          "used instead of world_file; empty: world_file"),
    # the camera zones and rate (defaults: config/vehicle.yaml); a frame at each odometry whose
    # stamp is a multiple of the camera period, in sim time
    *(Param(name, default, what, low=low, high=high)
      for name, default, what, low, high in camera_param_rows(
          ("rate_hz", "front_range_m", "front_half_angle_deg", "bottom_radius_m"))),
    Param("pinger_frequency_hz", 0.0, "the active pinger until /perception/pinger_frequency says "
          "otherwise [Hz]; 0: the world's first pinger", low=0.0, high=1e7),
    Param("odometry_gap_s", 0.05, "report a jump of the odometry stamps larger than this as a "
          "gap (counted, logged) [s]", low=0.0, high=100.0),
    Param("seed", 0, "seed of the realism's random draws (drawn with each stamp)", low=0,
          high=2**31 - 1),
    Param("position_noise_m", 0.0, "realism: standard deviation of the position error per axis "
          "[m]; 0 = exact", low=0.0, high=100.0),
    Param("yaw_noise_deg", 0.0, "realism: standard deviation of the yaw error [deg]", low=0.0,
          high=180.0),
    Param("bearing_noise_deg", 0.0, "realism: standard deviation of the pinger bearing's azimuth "
          "and elevation errors [deg]", low=0.0, high=90.0),
    Param("miss_probability", 0.0, "realism: chance that a seen object or obstacle is not "
          "reported", low=0.0, high=1.0),
    Param("false_positive_probability", 0.0, "realism: chance per frame and class of one "
          "spurious detection in the front zone", low=0.0, high=1.0),
    Param("dropouts_s", "", "realism: windows of sim time in which the cameras report nothing, "
          "'start:end, start:end' [s]; empty: none"),
    Param("position_noise_per_m", 0.0, "realism: growth of the position error's standard "
          "deviation per metre of range [m/m]", low=0.0, high=10.0),
    Param("position_noise_per_deg", 0.0, "realism: growth of the position error's standard "
          "deviation per degree off the camera's axis [m/deg]", low=0.0, high=10.0),
    Param("yaw_noise_per_m", 0.0, "realism: growth of the yaw error's standard deviation per "
          "metre of range [deg/m]", low=0.0, high=180.0),
    Param("miss_per_m", 0.0, "realism: growth of the miss probability per metre of range [1/m]",
          low=0.0, high=1.0),
    Param("miss_per_deg", 0.0, "realism: growth of the miss probability per degree off the "
          "camera's axis [1/deg]", low=0.0, high=1.0),
    Param("dropout_rate_per_min", 0.0, "realism: chance per minute of sim time of a dropout "
          "window drawn from the seed (with dropout_duration_s)", low=0.0, high=1.0),
    Param("dropout_duration_s", 0.0, "realism: length of a drawn dropout window [s]", low=0.0,
          high=60.0),
    Param("bearing_outlier_probability", 0.0, "realism: chance per frame that a pinger bearing "
          "is a reflection (azimuth error uniform over the circle)", low=0.0, high=1.0),
)


class PerceptionNode(VortexNode):
    """Publishes the six class topics, /perception/obstacles, /perception/pinger and
    /world/obstacles at each camera frame, /world/markers once (latched)."""

    PARAMS = (*PERCEPTION_PARAMS, *FRAME_PARAMS)

    def __init__(self, **kwargs) -> None:
        super().__init__("perception", self.PARAMS, **kwargs)
        p = self.p
        self.outages: tuple[tuple[float, float], ...] = ()
        if p["scenario_file"]:
            sc = load_scenario(p["scenario_file"])
            self.world = sc.world
            # the scenario's perception_outages_s: windows in which this node says nothing at
            # all (a perception process that hangs), unlike a dropout's empty frames
            self.outages = sc.sensor_faults.perception_outages_s
            if self.world is None:
                raise ParameterError(f"scenario_file: {p['scenario_file']} has no world")
        else:
            self.world = load_world(p["world_file"])
        try:
            zones = CameraZones(p["front_range_m"], p["front_half_angle_deg"], p["bottom_radius_m"])
            realism = Realism(**{k: p[k] for k in REALISM_NUMBERS},
                              dropouts_s=parse_dropouts(p["dropouts_s"]))
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.perception = Perception(self.world, zones, realism, p["seed"])
        if p["pinger_frequency_hz"] == 0.0:
            self.frequency = self.world.pingers[0].frequency_hz
        else:
            self.frequency = p["pinger_frequency_hz"]
            if self.world.pinger(self.frequency) is None:
                self.get_logger().warning(f"pinger_frequency_hz: no pinger at {self.frequency:g} "
                                          f"Hz in {self.world.name}; /perception/pinger stays "
                                          "silent until another frequency is selected")
        self.period_ns = int(round(NS / p["camera_rate_hz"]))
        self.next_ns = 0              # the next camera frame is due at this stamp
        self.last_ns: int | None = None
        self.frames = 0
        self.gaps = 0
        #: a jump of the odometry stamps larger than this is reported as a gap [ns]
        self.max_step_ns = int(round(p["odometry_gap_s"] * NS))
        self.pub_class = {c: self.publisher(C.PERCEPTION_CLASSES[c]) for c in CLASSES}
        self.pub_obstacles = self.publisher(C.PERCEPTION_OBSTACLES)
        self.pub_pinger = self.publisher(C.PINGER)
        self.pub_truth = self.publisher(C.WORLD_OBSTACLES)
        self.pub_markers = self.publisher(C.WORLD_MARKERS)
        self.publish(self.pub_markers, marker_array_msg(self.world.display_items(),
                                                        frames=self.frame_ids))
        self.subscribe(C.ODOMETRY, self.on_odometry, raw=True)
        self.subscribe(C.PINGER_FREQUENCY, self.on_frequency)
        self.get_logger().info(
            f"{self.world.name}: {len(self.world.objects)} objects, {len(self.world.obstacles)} "
            f"obstacles; camera {p['camera_rate_hz']:g} Hz, pinger {self.frequency:g} Hz"
            + (", realism on" if self.perception.realism else ""))

    def on_frequency(self, msg) -> None:
        f = self.decode("pinger frequency", frequency_from_msg, msg)
        if f is None:
            return
        if f == self.frequency:
            return
        self.frequency = f
        if self.world.pinger(f) is None:
            self.get_logger().warning(
                f"pinger frequency {f:g} Hz: no such pinger in {self.world.name} (it has "
                + ", ".join(f"{q.frequency_hz:g}" for q in self.world.pingers)
                + " Hz); /perception/pinger stays silent")
        else:
            self.get_logger().info(f"listening to the pinger at {f:g} Hz")

    def on_odometry(self, msg) -> None:
        o = self.decode("odometry", odometry_from_cdr, msg, frames=self.frame_ids)
        if o is None:
            return
        t = o.t_ns
        if self.last_ns is not None and t < self.last_ns:
            self.reject("odometry", f"out of order: stamp {t / NS:.3f} s after "
                        f"{self.last_ns / NS:.3f} s")
            return
        if self.last_ns is not None and t - self.last_ns > self.max_step_ns:
            # a hole in the stream (lost messages, or odometry slower than expected): frames
            # due in it are taken at the first odometry after it
            self.gaps += 1
            self.reject("odometry gap", f"{self.last_ns / NS:.3f} s -> {t / NS:.3f} s")
        self.last_ns = t
        if t < self.next_ns:
            return                         # not a camera frame (or the first step resent)
        self.next_ns = (t // self.period_ns + 1) * self.period_ns
        if any(a <= t / NS < b for a, b in self.outages):
            return
        obs = self.perception.observe(t, o.eta)
        for c in CLASSES:
            self.publish(self.pub_class[c], pose_array_msg(t, obs.objects[c], frames=self.frame_ids))
        self.publish(self.pub_obstacles, pose_array_msg(t, obs.obstacles, frames=self.frame_ids))
        self.publish(self.pub_truth, pose_array_msg(t, self.world.obstacle_states(t / NS),
                                                    frames=self.frame_ids))
        bearing = obs.pinger_bearing(self.frequency)
        if bearing is not None:
            self.publish(self.pub_pinger, bearing_msg(t, bearing, self.frequency,
                                                      frames=self.frame_ids))
        self.frames += 1

    def stats(self) -> dict:
        out = super().stats()
        out["camera_frames"] = self.frames
        out["odometry_gaps"] = self.gaps
        return out


def main(args=None) -> int:
    """Console script ``vortex-perception``."""
    return run_node(PerceptionNode, "vortex-perception", args)

