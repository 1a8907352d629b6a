# The first task of config/missions/robosub_2019.yaml (the gate): the mission of the
# repeatability tests of SIL (test_sil_repeat.py), short so that they stay cheap.
name: gate_mission
description: the gate of robosub_2019 (tests)
pingers:
  torpedo_board: 25000.0
  octagon: 30000.0
depth_tolerance_m: 0.15
heading_tolerance_deg: 8.0
settle_s: 1.0
confirm_detections: 3
abort_hold_s: 3.0
surface_depth_m: 0.0
defaults:
  depth_m: 1.5
  speed_mps: 0.4
  timeout_s: 150.0
  acceptance_m: 0.8
  final_acceptance_m: 0.3
  lost_timeout_s: 0.0
  search:
    pattern: scan
    step_deg: 45.0
    sweep_deg: 360.0
    dwell_s: 1.0
  on_failure:
    retries: 1
    then: skip
tasks:
- task: EnterGate
  section: small
  approach_m: 2.0
  pass_m: 2.0
  search:
    pattern: scan
    step_deg: 45.0
    sweep_deg: 360.0
    dwell_s: 1.0
  on_failure:
    retries: 1
    then: abort
