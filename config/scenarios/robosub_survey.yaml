# A fixed survey route through the RoboSub 2019 course (no supervisor yet): from the dock
# (coin flip heads) through the gate's small section, over path marker 1 and along its second
# section, past the two-sided buoy at 1 m, to the octagon. The diver of the world crosses in
# front of the vehicle between marker 1 and the buoys; the vehicle does not avoid it yet.
name: robosub_survey
description: Survey of the RoboSub 2019 course from the dock past the gate, a buoy and the octagon
world: robosub_2019
start: {coin_flip: heads}       # at the dock's launch point, at depth_m, heading north
waypoints:                      # [north, east] in odom (NED) [m]
  - [0.0, 0.0]                  # the launch point
  - [4.5, -0.41]                # the middle of the gate's small section
  - [7.2, -0.4]                 # over path marker 1's bend
  - [9.6, 2.0]                  # along its second section, towards the buoys
  - [11.0, 1.4]                 # past the two-sided buoy (its centre 1.6 m away)
  - [33.0, -3.0]                # the octagon's centre
depth_m: 1.5                    # the operating depth [m]
duration_s: 200.0
settle_s: 3.0
tuning:
  guidance: {u_max: 0.4, a_max: 0.1, mu: 0.02}
  path_generator: {lambda: 0.6}
