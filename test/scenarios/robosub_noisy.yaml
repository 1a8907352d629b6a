# The first seconds of the survey with every imperfection of the perception emulator on, for the
# determinism test (the same seed records the same perception, message for message).
name: robosub_noisy
description: Survey start with noisy perception (seeded)
world: robosub_2019
start: {coin_flip: heads}
waypoints:
  - [0.0, 0.0]
  - [4.5, -0.41]
  - [7.2, -0.4]
depth_m: 1.5
duration_s: 8.0
settle_s: 1.0
perception:
  seed: 42
  position_noise_m: 0.1
  yaw_noise_deg: 3.0
  bearing_noise_deg: 2.0
  miss_probability: 0.2
  false_positive_probability: 0.1
  dropouts_s: [[3.0, 4.0]]
tuning:
  guidance: {u_max: 0.4, a_max: 0.1, mu: 0.02}
  path_generator: {lambda: 0.6}
