# mission_short with a leak 30 s in (on the way through the gate): the mission file's response
# (surface at once) ends it in "MissionFailed: leak: ..." at the surface (test_health_sil.py).
name: mission_leak
description: gate, path marker and buoys; a leak at 30 s
world: robosub_2019
obstacles: []
mission: short_mission.yaml
mission_start_delay_s: 1.0
start: {coin_flip: heads}
depth_m: 0.3
duration_s: 90.0
settle_s: 2.0
leak_at_s: 30.0
battery: {start_percent: 90.0, drain_percent_per_min: 1.0}
