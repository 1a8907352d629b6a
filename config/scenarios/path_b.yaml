# Path B of the thesis (fig. 7.1b): sharp 90-degree turns at every waypoint.
# Same first tuning as path A (sec. 7.1.1), to show what the thesis saw in sec. 7.1.2.
name: path_b
description: Sharp 90-degree turns (thesis path B), first tuning of sec. 7.1.1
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
duration_s: 150.0
settle_s: 5.0
tuning:
  path_generator: {lambda: 0.35}
  guidance: {u_max: 0.5, a_max: 0.2, mu: 0.0}
