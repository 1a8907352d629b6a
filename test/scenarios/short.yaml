# A short path-following run for the SIL tests: two turns, ~8 m, ~20 s of sim time.
name: short
description: Short two-segment path for the system tests
waypoints:
  - [0.0, 0.0]
  - [4.0, 1.0]
  - [8.0, 0.0]
depth_m: 1.0
start:
  position_m: [0.0, 0.0, 0.8]
duration_s: 40.0
settle_s: 2.0
tuning:
  path_generator: {lambda: 0.35}
  guidance: {u_max: 0.5, a_max: 0.2, mu: 0.02}
