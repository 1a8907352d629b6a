# The RoboSub 2019 course, layout B: the same tasks as robosub_2019.yaml at other places and
# headings (sec. 2.6: "the tasks will be located at different places in the basin"). The course
# runs east from a dock on the basin's west side; the small gate section is on the right, path
# marker 1 turns left and marker 2 right (layout A: left section, right then left turns), and
# the distances between the tasks differ. Dimensions and their sources as in robosub_2019.yaml.
name: robosub_2019_b
description: RoboSub 2019 course, layout B (the course runs east; small section right; markers turn left then right)

basin:
  outline_m: [[-15.0, -3.0], [15.0, -3.0], [15.0, 42.0], [-15.0, 42.0]]
  bottom_depth_m: 4.88          # 16 ft [TD]

dock:
  outline_m: [[-2.5, -3.0], [2.5, -3.0], [2.5, -0.6], [-2.5, -0.6]]
  launch_point_m: [0.0, 0.0]
  edge_yaw_deg: 0.0             # the edge runs north-south: heads = east, tails = south

gate:
  center_m: [0.6, 4.7]
  yaw_deg: 90.0
  width_m: 3.048
  leg_height_m: 1.524
  top_depth_m: 0.3
  small_section: right
  small_fraction: 0.4
  pipe_diameter_m: 0.05

path_markers:
  - bend_m: [-0.314, 7.2]       # 2.5 m beyond the gate, behind its small section
    first_yaw_deg: 90.0
    turn_deg: -45.0             # towards the buoys
    section_length_m: 1.219
    section_width_m: 0.152
    thickness_m: 0.02
  - bend_m: [5.696, 13.21]      # 2 m after the middle of the buoys
    first_yaw_deg: 45.0
    turn_deg: 45.0              # towards the bins
    section_length_m: 1.219
    section_width_m: 0.152
    thickness_m: 0.02

buoys:                          # 1.8 m apart, 6.5 m along marker 1
  - center_m: [4.918, 11.16, 1.8]
    kind: three_sided
    yaw_deg: 225.0
    rpm: -2.0                   # anticlockwise seen from above
    width_m: 0.61
    height_m: 1.22
    thickness_m: 0.05
  - center_m: [3.645, 12.433, 1.8]
    kind: two_sided
    yaw_deg: 45.0
    width_m: 0.61
    height_m: 1.22
    thickness_m: 0.05

bins:
  center_m: [5.696, 17.71]      # 4.5 m along marker 2
  yaw_deg: 0.0
  bin_size_m: [0.6, 0.45, 0.3]
  spacing_m: 0.7
  lids: [open, closed]

torpedo_board:
  center_m: [2.196, 23.773, 2.2]    # 7 m from the bins
  yaw_deg: 300.0
  width_m: 1.22
  height_m: 1.22
  thickness_m: 0.05
  pinger:
    position_m: [1.696, 24.639, 4.88]
    frequency_hz: 25000.0       # the same pingers as layout A: the mission file knows them

octagon:
  center_m: [10.622, 30.843]    # 11 m from the board
  diameter_m: 2.74
  pipe_diameter_m: 0.1
  pinger:
    frequency_hz: 30000.0

obstacles:
  - name: diver                 # back and forth across the way from marker 1 to the buoys
    radius_m: 0.35
    depth_m: 1.5
    waypoints_m: [[3.5, 8.0], [-1.5, 12.0]]
    speed_mps: 0.25
    start_s: 5.0
    loop: true
  - name: rov                   # a slow vehicle circling near the bins, deeper
    radius_m: 0.3
    depth_m: 2.5
    waypoints_m: [[8.0, 16.0], [8.0, 20.0], [3.5, 20.0]]
    speed_mps: 0.2
    start_s: 0.0
    loop: true
