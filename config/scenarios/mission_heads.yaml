# The RoboSub 2019 mission (config/missions/robosub_2019.yaml) on layout A of the course, from the
# dock with the coin flip heads (thesis sec. 2.6). The supervisor decides everything from what the
# simulated perception sees; the world's moving obstacle is left out (mission_obstacle has it).
name: mission_heads
description: RoboSub 2019 mission, layout A, coin flip heads
world: robosub_2019
obstacles: []
mission: robosub_2019
mission_start_delay_s: 2.0      # the mission starts by itself (as at the competition)
start: {coin_flip: heads}
depth_m: 0.3                    # put in the water just below the surface
duration_s: 900.0
settle_s: 3.0
