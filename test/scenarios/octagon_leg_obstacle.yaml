# mission_obstacle's crossing (config/scenarios/mission_obstacle.yaml) without the 250 s of the
# mission before it: the vehicle starts where the mission leaves it after the torpedoes (at rest
# at the board's stand-off point), the leg towards the octagon's pinger begins 5.2 s in, and the
# ROV (0.25 m, 0.08 m/s) starts with the run: the vehicle meets its lane whatever the tasks
# before take. It gives way there and completes the leg in about 80 s (test_mission_loop.py,
# test_supervisor_sil.py); test_health_sil.py stops the risk manager (SIGSTOP) for 5 s of wall
# time as the leg starts.
name: octagon_leg_obstacle
description: the leg towards the octagon with the ROV crossing it (mission_obstacle, cut)
world: robosub_2019
obstacles:
  - name: rov
    radius_m: 0.25
    depth_m: 1.5
    waypoints_m: [[26.50, -2.13], [29.64, 2.99]]
    speed_mps: 0.08
    start_s: 0.0
    loop: false
mission: octagon_leg_mission.yaml
mission_start_delay_s: 5.2
start: {position_m: [23.83, 3.12, 1.5], yaw_deg: -3.0}
duration_s: 100.0
settle_s: 3.0
