# Path B with the thesis's other fix of sec. 7.1.2 ("varying u_d during transit ... by stopping
# or slowing down at path segment transitions"): a full stop at every waypoint, held for 3 s,
# then a new start from rest. u_d,max 0.5 m/s, u_dot_d,max 0.1 m/s^2, mu 0.03 as in the thesis.
name: path_b_stop
description: Sharp 90-degree turns, full stop and 3 s dwell at the waypoints (sec. 7.1.2)
waypoints:
  - [0.0, 0.0]
  - [6.0, 0.0]
  - [6.0, 6.0]
  - [12.0, 6.0]
  - [12.0, 0.0]
depth_m: 1.0
start:
  position_m: [0.0, 0.0, 1.0]
model_error_alpha: 0.0
bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
bias_slow: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
bias_period_s: 0.0
duration_s: 300.0
settle_s: 5.0
tuning:
  path_generator: {lambda: 0.35}
  guidance: {u_max: 0.5, a_max: 0.1, mu: 0.03, transition_speed_fraction: 0.0, dwell_s: 3.0}
