# The RoboSub 2019 mission (thesis sec. 2.6 and Fig. 5.2): the tasks in order, each with its
# parameters and its recovery. Positions come from perception, not from this file: the same file
# runs every layout (robosub_2019, robosub_2019_b) and both coin-flip headings.
# Checked by vortex_supervisor/mission_file.py; units SI (m, s, m/s, deg where named _deg).
name: robosub_2019
description: gate (small section), path marker, buoys, path marker, bins, torpedoes, octagon

pingers:                        # acoustic pingers and their frequencies [Hz]
  torpedo_board: 25000.0
  octagon: 30000.0

depth_tolerance_m: 0.15         # SetDepth (and every DP goal) within this of its depth
heading_tolerance_deg: 8.0      # a DP turn counts as done within this
settle_s: 1.0                   # ... held this long
confirm_detections: 3           # detections before a target counts as found
abort_hold_s: 3.0               # an abort holds position this long, then surfaces
surface_depth_m: 0.0

defaults:                       # for every task unless it says otherwise
  depth_m: 1.5
  speed_mps: 0.4                # cruise speed (<= the guidance's u_max)
  timeout_s: 150.0              # the task fails after this long (risk handling not counted)
  acceptance_m: 0.8             # circle of acceptance of the intermediate waypoints
  final_acceptance_m: 0.3       # ... of the task's last waypoint
  lost_timeout_s: 0.0           # 0: no lost-target check
  search: {pattern: scan, step_deg: 45.0, sweep_deg: 360.0, dwell_s: 0.0}
                                # dwell 0: a sweep, turning on without stopping at the headings
  on_failure: {retries: 1, then: skip}

tasks:
  - task: EnterGate             # launch, dive, find the gate, pass through its small section
    section: small              # small (40 %, more points) | large (60 %)
    approach_m: 2.0             # waypoint this far before the section's centre
    pass_m: 2.0                 # ... and this far past it
    search: {pattern: scan, step_deg: 45.0, sweep_deg: 360.0, dwell_s: 0.0}
    on_failure: {retries: 1, then: abort}

  - task: PathMarker            # the marker after the gate: pass along its second section
    follow_m: 2.0
    search: {pattern: advance, direction: previous_path, leg_m: 1.5, legs: 3, sweep_deg: 0.0}

  - task: TouchBuoys            # touch the buoy on the chosen side, then back off
    buoy: left                  # left | right | nearest, as seen from the approach
    approach_m: 2.0
    touch_distance_m: 0.34      # the vehicle's centre this far from the buoy's centre: the hull
                                # (radius 0.36 m) meets the buoy's face (0.05 m thick) and
                                # pushes it a few cm
    back_off_m: 1.5
    final_acceptance_m: 0.08    # all the way to the touch point
    lost_timeout_s: 3.0         # not seen for this long while in view: lost
    search: {pattern: scan, step_deg: 30.0, sweep_deg: 120.0, dwell_s: 0.0}

  - task: PathMarker            # the marker after the buoys
    name: PathMarker2
    depth_m: 3.5                # bottom targets: nearer the bottom, the front camera's 5 m
                                # reach 4.8 m across it (marker 2 from the back-off point)
    follow_m: 2.0
    search: {pattern: scan, step_deg: 45.0, sweep_deg: 360.0, dwell_s: 0.0}

  - task: Transition            # along the marker until the bins are under the bottom camera
    towards: bin
    depth_m: 3.5
    search: {pattern: advance, direction: path_marker, leg_m: 1.5, legs: 6, sweep_deg: 0.0}

  - task: DropMarkers           # hover over the bin and drop the markers
    bin: nearest                # left | right | nearest
    depth_m: 3.5
    drop_s: 2.0

  - task: Transition            # towards the torpedo board's pinger until the board is seen
    name: Transition2
    towards: torpedo_board
    pinger: torpedo_board
    search: {pattern: advance, direction: pinger, leg_m: 2.0, legs: 8, sweep_deg: 0.0}

  - task: ShootTorpedoes        # face the board from the stand-off point and fire
    standoff_m: 2.0
    aim_s: 2.0

  - task: Transition            # towards the octagon's pinger until the octagon is seen
    name: Transition3
    towards: octagon
    pinger: octagon
    search: {pattern: advance, direction: pinger, leg_m: 2.0, legs: 8, sweep_deg: 0.0}

  - task: EnterOctagon          # under the octagon's centre, then surface inside it
    depth_m: 1.5
