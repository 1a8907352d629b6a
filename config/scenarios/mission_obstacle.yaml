# The mission on layout A with a moving obstacle (a small ROV, 0.25 m) that crosses the vehicle's
# way slowly (0.08 m/s) on the leg from the torpedo board towards the octagon's pinger, in front
# of the vehicle: the mission manager sees it cross, gives way at its lane until it has passed,
# then goes on (docs/mission.md, "Obstacle lanes"). Timed for the in-process loop: the ROV starts
# 5.2 s before the vehicle begins Transition3 (253.0 s), as in the leg alone
# (test/scenarios/octagon_leg_obstacle.yaml). When the tasks before take longer or shorter,
# time it again: start_s = the time of Transition3/SetDepth - 5.2 s (test_mission_loop.py
# checks that the vehicle still gives way).
name: mission_obstacle
description: RoboSub 2019 mission, layout A, heads, an obstacle crossing on the way to the octagon
world: robosub_2019
obstacles:
  - name: rov
    radius_m: 0.25
    depth_m: 1.5
    waypoints_m: [[26.50, -2.13], [29.64, 2.99]]   # across the legs towards the octagon, through (28.1, 0.4)
    speed_mps: 0.08
    start_s: 247.8
    loop: false
mission: robosub_2019
mission_start_delay_s: 2.0
start: {coin_flip: heads}
depth_m: 0.3
duration_s: 900.0
settle_s: 3.0
