# Default tuning of the guidance and control stack, in ROS 2 params-file format (one section per
# node; the in-process closed loop reads the same file). Units: SI. Scenario files override
# single values under `tuning:` with the same node/parameter names.
# Sections are `/**` (every node) and `/**/<node>` (that node under any namespace).
# Thrust allocation (sec. 3.3; weights and priorities are our addition: docs/allocation.md), in
# the wildcard section because two nodes take them: the thrust allocator, and the controller,
# whose lead filter acts on what the same allocator attains (vortex_control/lead.py). Nodes that
# do not declare them ignore them. (A scenario's overrides go under `thrust_allocator:`.)
/**:
  ros__parameters:
    # Per-DOF weight of the wrench error [1/N, 1/(N m)]; 0 = one over the DOF's attainable half
    # range (vortex-allocate --limits), so no unit dominates; all 1.0 = the thesis's 2-norm.
    dof_weights: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # c_j of the least-norm objective sum c_j f_j^2 (wear, a weak thruster), one per thruster
    thruster_weights: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    # Strict priority under saturation, highest first; "none" = one weighted problem
    priority: "heave,roll,pitch > yaw > surge,sway"

/**/path_generator:
  ros__parameters:
    # lambda of sec. 6.1.2: length of the path tangent at the waypoints [m per unit theta]
    lambda: 0.35

/**/guidance:
  ros__parameters:
    u_max: 0.5                      # u_d,max [m/s] (sec. 6.3)
    a_max: 0.2                      # u_dot_d,max [m/s^2]
    mu: 0.02                        # unit-tangent gradient update-law gain (6.5); 0 = tracking
    ramp_offset_m: 0.05             # start shift of the tanh ramp [m] (the thesis's lambda << 1)
    transition_speed_fraction: 1.0  # speed at interior waypoints / u_max; 1 = no slowdown, 0 = stop
    dwell_s: 0.0                    # time held at rest at each interior waypoint with a full stop [s]
    # DP setpoint reference model (vortex_guidance/modes.py): critically damped, speed-limited
    dp_omega: 0.6                   # [rad/s]
    dp_speed_max: 0.25              # [m/s]
    dp_yaw_rate_max: 0.35           # [rad/s] (20 deg/s)
    risk_deceleration: 0.8          # RISK_DP stops with this deceleration [m/s^2] (a_max: 0.2)

/**/controller:
  ros__parameters:
    # Backstepping maneuvering controller, surge/sway/yaw (6.16, 6.22)
    K1: [0.5, 0.5, 1.0]             # [1/s]
    K2: [20.0, 20.0, 4.0]           # [N s/m, N s/m, N m s/rad]
    kappa: 0.5                      # Young's-inequality weight
    Ki: [0.0, 0.0, 0.0]             # integral gain on xi = int z2 dt (6.21); 0 = PD (thesis 7.1)
    xi_max: [2.0, 2.0, 0.5]         # anti-windup bound on |xi| [m, m, rad]
    # Depth (sec. 3.5.4): third-order reference model + PID with acceleration feedforward
    depth_omega_ref: 0.6            # [rad/s]
    depth_zeta_ref: 1.0
    depth_Kp: 60.0                  # [N/m]
    depth_Ki: 6.0                   # [N/(m s)]
    depth_Kd: 50.0                  # [N s/m]
    # Roll and pitch level hold (PD)
    roll_Kp: 10.0                   # [N m/rad]
    roll_Kd: 4.0                    # [N m s/rad]
    pitch_Kp: 10.0
    pitch_Kd: 4.0
    # Thruster-lag compensation: lead (1 + T_lag s)/(1 + T_f s) on the wrench (vortex_control/lead.py)
    lag_compensation_s: 0.4         # T_lag, the thruster time constant to cancel [s]; 0 = off
    lag_filter_s: 0.1               # T_f, the lag left [s]; high-frequency gain T_lag/T_f = 4
    control_period_s: 0.02          # [s] (50 Hz)

/**/thrust_allocator:
  ros__parameters:
    # (the allocation settings dof_weights, thruster_weights, priority: in "/**" above)
    # Failure detector (vortex_control/failure_detector.py): a thruster whose estimated
    # effectiveness stays below the threshold is reported failed on /thrusters/health.
    failure_detection: true
    detection_threshold: 0.4        # effectiveness (1 healthy, 0 dead) below which it has failed
    detection_confirm_s: 0.4        # for this long [s]
    detection_min_force_N: 2.0      # judged only while commanded at least this much [N]
    odometry_velocity_noise: [0.005, 0.002]   # std of the odometry's velocity [m/s, rad/s]

/**/simulator:
  ros__parameters:
    substeps: 1                     # RK4 steps of the plant per control period
