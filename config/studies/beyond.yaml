# Beyond the thesis: our improvements beside its configuration, the mu investigation, ideal
# thrusters, and a Monte-Carlo robustness study. Run: vortex-study beyond.
name: beyond
description: Our improvements beside the thesis's configuration; Monte-Carlo robustness
defaults:
  tuning:
    controller: {lag_compensation_s: 0.0}
    thrust_allocator: {dof_weights: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0], priority: none}
experiments:
  # the allocation: sec. 3.3's plain 2-norm, each DOF weighted by its attainable range, and the
  # stack's default (range weights and priority levels), thesis controller; then the stack as
  # shipped (its allocation and the lead filter)
  - name: allocation
    section: "allocation weights and priorities"
    scenario: path_a
    runs:
      - {label: "path A, sec. 3.3"}
      - label: "path A, range weights"
        tuning: {thrust_allocator: {dof_weights: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}}
      - label: "path A, range weights + priority"
        tuning: {thrust_allocator: {dof_weights: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], priority: "heave,roll,pitch > yaw > surge,sway"}}
      - label: "path A, as shipped (+ lead)"
        tuning: {thrust_allocator: {dof_weights: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], priority: "heave,roll,pitch > yaw > surge,sway"},
                 controller: {lag_compensation_s: 0.4}}
      - {label: "path B, sec. 3.3", waypoints: [[0.0, 0.0], [6.0, 0.0], [6.0, 6.0], [12.0, 6.0], [12.0, 0.0]]}
      - label: "path B, range weights"
        waypoints: [[0.0, 0.0], [6.0, 0.0], [6.0, 6.0], [12.0, 6.0], [12.0, 0.0]]
        tuning: {thrust_allocator: {dof_weights: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}}
      - label: "path B, range weights + priority"
        waypoints: [[0.0, 0.0], [6.0, 0.0], [6.0, 6.0], [12.0, 6.0], [12.0, 0.0]]
        tuning: {thrust_allocator: {dof_weights: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], priority: "heave,roll,pitch > yaw > surge,sway"}}
      - label: "path B, as shipped (+ lead)"
        waypoints: [[0.0, 0.0], [6.0, 0.0], [6.0, 6.0], [12.0, 6.0], [12.0, 0.0]]
        tuning: {thrust_allocator: {dof_weights: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], priority: "heave,roll,pitch > yaw > surge,sway"},
                 controller: {lag_compensation_s: 0.4}}
  # thruster-lag compensation (our lead filter, lag_compensation_s 0.4) on and off
  - name: lead
    section: "lead filter (1 + 0.4 s)/(1 + 0.1 s) on the wrench"
    scenario: path_a
    runs:
      - {label: "path A, thesis"}
      - {label: "path A, lead", tuning: {controller: {lag_compensation_s: 0.4}}}
      - {label: "path B, thesis", waypoints: [[0.0, 0.0], [6.0, 0.0], [6.0, 6.0], [12.0, 6.0], [12.0, 0.0]]}
      - {label: "path B, lead", waypoints: [[0.0, 0.0], [6.0, 0.0], [6.0, 6.0], [12.0, 6.0], [12.0, 0.0]],
         tuning: {controller: {lag_compensation_s: 0.4}}}
  - name: lead_7_2
    section: "lead filter on the sec. 7.2 runs"
    scenario: robustness
    grid:
      model_error_alpha: [0.0, 0.5, -0.5]
      tuning.controller.lag_compensation_s: [0.0, 0.4]
  # why mu = 0.02 does nothing measurable here: sweep mu over three decades (path A, first tuning)
  - name: mu_sweep
    section: "update-law gain mu"
    scenario: path_a
    grid: {tuning.guidance.mu: [0.0, 0.02, 0.1, 0.3, 1.0, 3.0]}
  - name: mu_sweep_7_2
    section: "update-law gain mu, sec. 7.2 path, alpha +0.5"
    scenario: robustness
    grid: {tuning.guidance.mu: [0.0, 0.02, 0.1, 0.3, 1.0, 3.0]}
  # ideal thrusters: no force bounds (the allocation is T^+ tau, the plant unclipped)
  - name: ideal_thrusters
    section: "saturation"
    scenario: path_b
    runs:
      - {label: "T200 bounds"}
      - {label: "no bounds", no_saturation: true}
  # Monte Carlo: random 8-waypoint paths, model error, a constant bias and a thruster lag drawn
  # per run; the sec. 7.2 tuning, thesis controller and ours (lead + integral action)
  - name: mc_thesis
    section: "Monte Carlo, thesis controller"
    scenario: robustness
    defaults: {duration_s: 600.0, tuning: {guidance: {mu: 0.02}}}
    monte_carlo:
      runs: 40
      seed: 2019
      waypoints: {count: 8, step_m: [3.0, 6.0], turn_deg: [-60.0, 60.0]}
      model_error_alpha: [-0.5, 0.5]
      bias: [[-2.0, 2.0], [-2.0, 2.0], 0.0, 0.0, 0.0, [-0.2, 0.2]]
      thruster_time_constant_s: [0.2, 0.6]
      success: {cross_track_max_m: 0.25, heading_error_max_deg: 10.0}
  - name: mc_ours
    section: "Monte Carlo, lead filter and integral action"
    scenario: robustness
    defaults: {duration_s: 600.0, tuning: {guidance: {mu: 0.02}, controller: {lag_compensation_s: 0.4, Ki: [2.0, 2.0, 0.5]}}}
    monte_carlo:   # (the same draws as mc_thesis: config files hold no YAML aliases)
      runs: 40
      seed: 2019
      waypoints: {count: 8, step_m: [3.0, 6.0], turn_deg: [-60.0, 60.0]}
      model_error_alpha: [-0.5, 0.5]
      bias: [[-2.0, 2.0], [-2.0, 2.0], 0.0, 0.0, 0.0, [-0.2, 0.2]]
      thruster_time_constant_s: [0.2, 0.6]
      success: {cross_track_max_m: 0.25, heading_error_max_deg: 10.0}
