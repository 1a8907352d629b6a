# A short mission for the SIL tests of the supervisor: the first three tasks of the RoboSub
# mission (gate, path marker, buoys) on layout A from the dock, coin flip heads.
name: mission_short
description: gate, path marker and buoys of the RoboSub 2019 mission (tests)
world: robosub_2019
obstacles: []
mission: short_mission.yaml
mission_start_delay_s: 1.0
start: {coin_flip: heads}
depth_m: 0.3
duration_s: 300.0
settle_s: 2.0
