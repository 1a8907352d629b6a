# Path B with the other fix of sec. 7.1.2 ("tuning path parameter lambda"): a larger lambda
# rounds the turns, so the heading reference turns slower; u_d,max 0.5, u_dot_d,max 0.1, mu 0.03.
# (The thesis used lambda = 5 with u_d,max 0.15; lambda = 3 is enough here, and beyond about
# 1.84 x the chord the path doubles back and the waypoint is refused.)
name: path_b_lambda
description: Sharp 90-degree turns, rounder path (lambda 3, sec. 7.1.2)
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
duration_s: 200.0
settle_s: 5.0
tuning:
  path_generator: {lambda: 3.0}
  guidance: {u_max: 0.5, a_max: 0.1, mu: 0.03, transition_speed_fraction: 1.0}
