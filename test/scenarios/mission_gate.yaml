# The repeatability tests of SIL (test_sil_repeat.py): the first task of the RoboSub mission
# (the gate, small section) on layout A from the dock, coin flip heads.
name: mission_gate
description: the gate of the RoboSub 2019 mission (tests)
world: robosub_2019
obstacles: []
mission: gate_mission.yaml
mission_start_delay_s: 1.0
start: {coin_flip: heads}
depth_m: 0.3
duration_s: 90.0
settle_s: 2.0
