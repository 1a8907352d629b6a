# The RoboSub 2019 course ("TRANSDEC-vania", thesis sec. 2.6) in a quarter of the TRANSDEC basin,
# layout A. Frame odom: NED [m] (x north, y east, z down, 0 at the surface), origin at the dock's
# launch point; yaw [deg] from north towards east. Format: docs/world.md, "World files".
#
# Sources of the numbers:
#  [T]  the thesis, sec. 2.6 (text) and its figs. 2.12-2.15, which reproduce the drawings of
#       the RoboSub 2019 handbook (their numbers are in the figures, not in the text);
#  [H]  RoboSub 2019 Mission and Scoring, "TRANSDEC-vania", version 2, June 30 2019;
#  [TD] the TRANSDEC facility (NIWC Pacific, San Diego): an elliptical basin 300 ft x 200 ft,
#       38 ft deep in the centre, 16 ft in the rest, where the course is laid out;
#  [A]  our assumption, where neither gives a number (marked so; change it when you know better).
name: robosub_2019
description: RoboSub 2019 course, layout A (gate ahead of the dock, markers turning right then left)

basin:
  # A quarter of the basin [T fig. 2.10]: about 150 ft x 100 ft of the 300 ft x 200 ft [TD].
  outline_m: [[-3.0, -15.0], [42.0, -15.0], [42.0, 15.0], [-3.0, 15.0]]
  bottom_depth_m: 4.88          # 16 ft [TD]

dock:
  # The start dock [T fig. 2.10, the yellow area]: a deck at the basin's south edge.
  outline_m: [[-3.0, -2.5], [-0.6, -2.5], [-0.6, 2.5], [-3.0, 2.5]]
  launch_point_m: [0.0, 0.0]    # where the vehicle is put in the water, 0.6 m off the edge
  edge_yaw_deg: 90.0            # the dock's edge runs east-west: heads = north, tails = west

gate:
  center_m: [4.5, 0.5]          # middle between the legs; 4.5 m out, so every post is within
                                # 5 m of the launch point (a scan from the start sees it)
  yaw_deg: 0.0                  # normal of the gate, the way through from the dock's side
  width_m: 3.048                # 10 ft between the legs [T fig. 2.12]
  leg_height_m: 1.524           # 5 ft orange legs [T fig. 2.12]
  top_depth_m: 0.3              # the black top pipe floats "just below the surface" [T]; 0.3 m [A]
  small_section: left           # looking along yaw_deg
  small_fraction: 0.4           # the small section is 40 % of the gate [T]
  pipe_diameter_m: 0.05         # 2 in PVC [A]

path_markers:                   # two orange sections, the second turned +-45 deg on the first [T]
  - bend_m: [7.2, -0.4]         # 2.7 m beyond the gate, behind its small section
    first_yaw_deg: 0.0
    turn_deg: 45.0              # second section towards the buoys
    section_length_m: 1.219     # 4 ft [T fig. 2.13]
    section_width_m: 0.152      # 6 in [T fig. 2.13]
    thickness_m: 0.02           # [A]; lies on the bottom (depth_m not given)
  - bend_m: [12.86, 5.26]       # 2.5 m after the middle of the buoys
    first_yaw_deg: 45.0
    turn_deg: -45.0             # second section towards the bins
    section_length_m: 1.219
    section_width_m: 0.152
    thickness_m: 0.02

buoys:                          # moored side by side, 2 m apart, 5.5 m along marker 1 [T]
  - center_m: [11.80, 2.78, 1.5]
    kind: two_sided             # a flat buoy with an image on both sides [T]
    yaw_deg: 225.0              # face normal, facing marker 1
    width_m: 0.61               # 2 ft x 4 ft faces [A] (fig. 2.14's numbers are not in the text)
    height_m: 1.22
    thickness_m: 0.05           # [A]
  - center_m: [10.38, 4.20, 1.5]
    kind: three_sided           # a triangular prism, one image per face, turning [T]
    yaw_deg: 225.0              # normal of face 0 at t = 0
    rpm: 3.0                    # 1 to 5 RPM [T]; positive: clockwise seen from above
    width_m: 0.61               # [A], as the two-sided buoy
    height_m: 1.22
    thickness_m: 0.05

bins:                           # two bins in one frame, one open, one closed [T]
  center_m: [18.36, 5.26]       # middle of the frame, 5.5 m along marker 2; on the bottom
  yaw_deg: 90.0                 # the frame's long axis: bin 1 west, bin 2 east
  bin_size_m: [0.6, 0.45, 0.3]  # along the long axis, across, height [A]
  spacing_m: 0.7                # between the bins' centres [A]
  lids: [closed, open]

torpedo_board:
  center_m: [26.0, 3.0, 2.0]    # 8 m from the bins
  yaw_deg: 180.0                # normal, facing the bins
  width_m: 1.22                 # 4 ft x 4 ft [A] (fig. 2.15's numbers are not in the text)
  height_m: 1.22
  thickness_m: 0.05             # [A]
  pinger:                       # "located close to the board" [T]
    position_m: [27.0, 3.0, 4.88]   # 1 m behind it, on the bottom
    frequency_hz: 25000.0       # RoboSub pingers sound at 25-40 kHz [H]

octagon:                        # a floating octagon on the surface, a pinger at its centre [T]
  center_m: [33.0, -3.0]        # 9.2 m from the board
  diameter_m: 2.74              # 9 ft across the corners [A]
  pipe_diameter_m: 0.1          # its floats [A]
  pinger:
    frequency_hz: 30000.0       # on the bottom below the centre

obstacles:
  # A diver swimming across the way from marker 1 to the buoys during the first minute, at the
  # vehicle's operating depth (sec. 5.2.2's dynamic obstacle).
  - name: diver
    radius_m: 0.4
    depth_m: 1.5
    waypoints_m: [[11.0, -1.6], [5.0, 4.4]]
    speed_mps: 0.3
    start_s: 15.0
    loop: false
