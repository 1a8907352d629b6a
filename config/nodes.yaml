# Run-time parameters of the nodes (ROS 2 params-file format, one section per node): input
# checks, the watchdog, files, the simulator's stepping. The algorithms' tuning is in
# tuning.yaml (which the in-process loop reads too). Nodes take both:
#   vortex-guidance --ros-args --params-file config/nodes.yaml --params-file config/tuning.yaml
# vortex-sil and the launch files pass both, then a run's own overrides. Every parameter is
# described, with its range, in `ros2 param describe` and in the node's source (PARAMS).
# Sections are `/**/<node>`: they apply to the node under any namespace (a plain `guidance:`
# would be `/guidance`, the root namespace only, and be silently ignored under /manta).
/**:
  ros__parameters:
    # The frames messages carry and inputs must carry (a wrong one is rejected and counted), for
    # every node that reads or writes framed messages: NED world, FRD body.
    world_frame: odom
    body_frame: base_link
    # The safe start (the nodes that obey the operator): thrusters off and the stack not driving
    # until the operator's latched /control/kill_switch false and /control/operation_mode
    # AUTONOMOUS say otherwise. vortex-sil writes false / AUTONOMOUS into its params file.
    start_killed: true
    start_operation_mode: MANUAL

/**/recorder:
  ros__parameters:
    output: vortex_run.mcap         # the bag to write (overwritten)
    topics: [/clock, /odometry, /guidance/waypoints, /guidance/path, /guidance/segments,
             /guidance/reference, /guidance/reference_pose, /guidance/status,
             /supervisor/control_mode, /supervisor/mode_request,
             /supervisor/risk_state, /supervisor/risk_heartbeat, /supervisor/mission_state, /supervisor/dp_setpoint,
             /supervisor/speed, /supervisor/segment_table, /control/wrench, /control/state,
             /thrusters/forces,
             /perception/gate, /perception/path_marker, /perception/buoy, /perception/bin,
             /perception/torpedo_board, /perception/octagon, /perception/obstacles,
             /perception/pinger, /perception/pinger_frequency, /world_model/tracks,
             /world/obstacles, /world/markers,
             /thrusters/health, /thrusters/pwm, /control/kill_switch, /control/operation_mode,
             /supervisor/start_switch, /power/battery, /sensors/leak,
             /diagnostics]
    # (names as in the root namespace, the contract's; recorded under the recorder's own:
    # /manta/odometry under /manta)
    chunk_size_kib: 32              # MCAP chunk [KiB]; a SIGKILL loses the chunk in progress
    flush_period_s: 1.0             # also close a chunk this old [s wall]

/**/waypoint_source:
  ros__parameters:
    scenario_file: path_a           # waypoints and depth_m of this scenario

/**/mission_manager:
  ros__parameters:
    mission_file: robosub_2019      # config/missions/robosub_2019.yaml
    objective_file: ~/.ros/vortex_mission_objective.json   # written on every change
    resume_window_s: 120.0          # a store younger than this is resumed from [s wall]
    start_delay_s: -1.0             # < 0: only the start service or start switch (SIL: >= 0)
    start_countdown_s: 10.0         # from the start (service, switch) to moving [s]
    tick_period_s: 0.1              # [s]
    # the camera zones and rate: config/vehicle.yaml's cameras (front_range_m, ...)
    vehicle_file: vehicle.yaml      # whose thrusters the mission's health needs are judged on
    quiet_wall_s: 0.5               # a stale stream also unheard this long [s wall] (SIL at 5x)
    operating_area_m: ""            # "x,y; x,y; ..." [m]: detections outside are refused
    clearance_m: 0.5                # hull surface to object surface, every path [m]
    hull_radius_m: 0.36             # [m]

/**/risk_manager:
  ros__parameters:
    distance_m: 2.0                 # an obstacle closer than this ... (sec. 5.2.2) [m]
    half_angle_deg: 20.0            # ... within this of the surge axis is a risk [deg]
    clear_s: 3.0                    # the zone clear this long, [s]
    keep_clear_m: 3.0               # ... and the obstacles seen this far, before going on [m]
    memory_s: 15.0                  # [s]
    blackout_s: 2.0                 # no frame judged this long: the next starts a risk [s]
    odometry_timeout_s: 1.0         # [s]

/**/control_mode_manager:
  ros__parameters:
    risk_timeout_s: 1.0             # a risk manager silent this long counts as a risk [s]
    risk_quiet_wall_s: 0.5          # ... and nothing from it for this long [s wall]

/**/path_generator:
  ros__parameters:
    samples_per_segment: 50         # points per segment of the displayed /guidance/path

/**/guidance:
  ros__parameters:
    odometry_timeout_s: 0.5         # odometry further than this from the node clock is rejected [s]
    control_period_s: 0.02          # the odometry period (step of the DP reference model) [s]
    reference_pose_period_s: 0.1    # /guidance/reference_pose for display at 10 Hz; 0 = 50 Hz
    pairing: newest                 # newest fresh input (robot); vortex-sil sets exact (lockstep)

/**/controller:
  ros__parameters:
    vehicle_file: vehicle.yaml      # M, D (the controller's model)
    odometry_timeout_s: 0.5         # [s]
    pairing: newest                 # each reference with the newest odometry; exact: by stamp

/**/thrust_allocator:
  ros__parameters:
    vehicle_file: vehicle.yaml      # thruster matrix T and limits
    watchdog_timeout_s: 0.3         # zero thrust after this long without a valid wrench [s]
    watchdog_period_s: 0.1          # zeros repeated this often while it holds [s]
    pairing: newest                 # the newest wrench (depth-1 queue); exact: every one

/**/perception:
  ros__parameters:
    scenario_file: ""               # vortex-sil: the scenario (its world and obstacles)
    world_file: robosub_2019        # config/worlds/<name>.yaml or a path (vortex-sil: the scenario's)
    # the camera zones and rate: config/vehicle.yaml's cameras (front_range_m, ...)
    pinger_frequency_hz: 0.0        # until /perception/pinger_frequency: 0 = the world's first pinger
    odometry_gap_s: 0.05            # a larger jump of the odometry stamps is logged as a gap [s]
    seed: 0                         # realism (all off here; a scenario's perception: block sets them)
    position_noise_m: 0.0           # [m]
    yaw_noise_deg: 0.0              # [deg]
    bearing_noise_deg: 0.0          # [deg]
    miss_probability: 0.0
    false_positive_probability: 0.0
    dropouts_s: ""                  # "start:end, ..." [s]
    position_noise_per_m: 0.0       # growth with range [m/m] ...
    position_noise_per_deg: 0.0     # ... and off the camera's axis [m/deg]
    yaw_noise_per_m: 0.0            # [deg/m]
    miss_per_m: 0.0                 # [1/m]
    miss_per_deg: 0.0               # [1/deg]
    dropout_rate_per_min: 0.0       # drawn dropouts: chance per minute ...
    dropout_duration_s: 0.0         # ... of a window this long [s]
    bearing_outlier_probability: 0.0

/**/thruster_interface:
  ros__parameters:
    vehicle_file: vehicle.yaml      # thrusters.interface: ESC direction, trim, dead band, channels
    supply_voltage_V: 12.0          # the thrusters' supply [V] (thesis sec. 3.3); 10..20
    watchdog_timeout_s: 0.5         # neutral after this long without valid forces [s]
    neutral_period_s: 0.1           # neutral pulses repeated this often while neutral [s]

/**/simulator:
  ros__parameters:
    vehicle_file: vehicle.yaml
    scenario_file: ""               # start pose, alpha, bias, goal, duration; "" = origin, nominal
    step_s: 0.02                    # simulation step = odometry period [s]
    clock_period_s: 0.1             # /clock every 0.1 s of sim time
    real_time: false                # false: lockstep
    duration_s: 0.0                 # 0: the scenario's duration_s
    arrival_radius_m: 0.05          # the run ends settle_s after arriving this close [m]
    startup_settle_s: 0.3           # [s wall]
    startup_timeout_s: 30.0         # [s wall]
    resend_period_s: 0.5            # [s wall]
    first_step_settle_s: 0.2        # [s wall]
    stall_timeout_s: 10.0           # [s wall]
    progress: false                 # progress lines on stdout every 5 s
    recorder_lag_s: 0.0             # lockstep: wait for a recorder this far behind [s]; 0: none
    lockstep_round_s: 0.0           # lockstep: supervisor rounds this often [s]; 0: none (vortex-sil sets it for a mission)
    lockstep_participants: ""       # ... the nodes in them (vortex-sil sets them)
