# The same mission file on layout B of the course (robosub_2019_b: the tasks at other places and
# headings, the small gate section on the other side, the markers turning the other way): the
# mission does not depend on where the tasks are. Coin flip heads; no moving obstacles.
name: mission_layout_b
description: RoboSub 2019 mission, layout B, coin flip heads
world: robosub_2019_b
obstacles: []
mission: robosub_2019
mission_start_delay_s: 2.0
start: {coin_flip: heads}
depth_m: 0.3
duration_s: 900.0
settle_s: 3.0
