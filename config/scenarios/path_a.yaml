# Path A of the thesis (fig. 7.1a): gentle turns, little change of direction at the waypoints.
# First tuning of sec. 7.1.1 (u_d,max 0.5 m/s, u_dot_d,max 0.2 m/s^2, lambda 0.35, mu 0).
name: path_a
description: Gentle turns (thesis path A), first tuning of sec. 7.1.1
waypoints:            # [north, east] in odom (NED) [m]
  - [0.0, 0.0]
  - [6.0, 1.5]
  - [12.0, 0.5]
  - [18.0, 2.5]
  - [24.0, 1.0]
depth_m: 1.0          # commanded depth (positive down) [m]
start:
  position_m: [0.0, 0.0, 0.8]   # [north, east, down]; yaw defaults to the first chord
model_error_alpha: 0.0          # eq. (7.1): plant M, D = (1 + alpha) x estimates
bias: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # constant body bias wrench b [N, N m]
bias_slow: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # amplitude of b_slow sin(2 pi t / bias_period_s)
bias_period_s: 0.0    # [s]; > 0 when bias_slow is given
duration_s: 150.0     # longest run [s]
settle_s: 5.0         # kept after the last waypoint (DP) [s]
tuning:
  path_generator: {lambda: 0.35}
  guidance: {u_max: 0.5, a_max: 0.2, mu: 0.0}
