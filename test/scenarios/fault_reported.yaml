# The short SIL test path with thruster 0 failing at 8 s, reported on /thrusters/health by the simulator.
name: fault_reported
description: Short two-segment path, one thruster dies mid-run (reported)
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
thruster_faults:
  - {index: 0, at_s: 8.0, kind: dead, reported: true}
