# The leg of the RoboSub 2019 mission from the torpedo board towards the octagon's pinger, alone
# (config/missions/robosub_2019.yaml's Transition3): for test/scenarios/octagon_leg_obstacle.yaml.
name: octagon_leg
description: from the torpedo board's stand-off point towards the octagon's pinger
pingers:
  torpedo_board: 25000.0
  octagon: 30000.0
defaults:
  depth_m: 1.5
  speed_mps: 0.4
  timeout_s: 150.0
tasks:
  - task: Transition
    name: Transition3
    towards: octagon
    pinger: octagon
    search: {pattern: advance, direction: pinger, leg_m: 2.0, legs: 8, sweep_deg: 0.0}
