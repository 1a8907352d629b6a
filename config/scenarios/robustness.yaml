# Controller robustness against model error (thesis sec. 7.2): the path of sec. 7.2 tuning
# (u_d,max 0.2 m/s, u_dot_d,max 0.05 m/s^2, mu 0.02, lambda 0.8) on path A's waypoints, with the
# plant heavier than the controller's model (alpha = +0.5, the "underestimate" of sec. 7.2.2).
name: robustness
description: Sec. 7.2 tuning with alpha = +0.5 (plant 50 % heavier than the model)
waypoints:
  - [0.0, 0.0]
  - [6.0, 1.5]
  - [12.0, 0.5]
  - [18.0, 2.5]
  - [24.0, 1.0]
depth_m: 1.0
start:
  position_m: [0.0, 0.0, 1.0]
model_error_alpha: 0.5
bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
bias_slow: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
bias_period_s: 0.0
duration_s: 300.0
settle_s: 5.0
tuning:
  path_generator: {lambda: 0.8}
  guidance: {u_max: 0.2, a_max: 0.05, mu: 0.02}
