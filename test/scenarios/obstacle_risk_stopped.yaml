# mission_obstacle (config/scenarios) up to just after the obstacle crossing on the leg towards
# the octagon (about 258 s): test_health_sil.py stops the risk manager (SIGSTOP) for 5 s of wall
# time as that leg begins, so that the crossing comes while it does not answer.
name: obstacle_risk_stopped
description: RoboSub 2019 mission, layout A, heads, the obstacle crossing; a time limit after it
world: robosub_2019
obstacles:
  - name: rov
    radius_m: 0.25
    depth_m: 1.5
    waypoints_m: [[26.50, -2.13], [29.64, 2.99]]
    speed_mps: 0.08
    start_s: 225.5
    loop: false
mission: robosub_2019
mission_start_delay_s: 2.0
start: {coin_flip: heads}
depth_m: 0.3
duration_s: 300.0
settle_s: 3.0
