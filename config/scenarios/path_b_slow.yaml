# Path B with the thesis's fix of sec. 7.1.2 ("varying u_d during transit"): slow down to a
# fraction of u_d,max at every waypoint so the heading can follow the sharp turns.
# u_d,max 0.5 m/s, u_dot_d,max 0.1 m/s^2, mu 0.03 as in the thesis; 20 % speed at the waypoints.
name: path_b_slow
description: Sharp 90-degree turns, slowing down at the waypoints (sec. 7.1.2)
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
  path_generator: {lambda: 0.35}
  guidance: {u_max: 0.5, a_max: 0.1, mu: 0.03, transition_speed_fraction: 0.2}
