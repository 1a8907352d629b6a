# Every experiment of the thesis's sec. 7.1-7.2, in the thesis's configuration: its controller
# (no thruster-lag compensation: lag_compensation_s 0), the 0.4 s thruster lag and the T200
# saturation of ch. 7, and the allocation of sec. 3.3 (bounded least squares on the plain 2-norm
# of the wrench error: dof_weights all 1, no priority levels; the stack's default weights each DOF
# by its range and prioritises heave, roll, pitch > yaw > surge, sway: beyond.yaml compares them).
# Run: vortex-study chapter7 (docs/results.md: python -m vortex_sim.results).
name: chapter7
description: Thesis ch. 7 (sec. 7.1 parameter study, sec. 7.2 robustness), thesis configuration
defaults:
  tuning:
    controller: {lag_compensation_s: 0.0}
    thrust_allocator: {dof_weights: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0], priority: none}
experiments:
  # ---- sec. 7.1.1, path A: first tuning u_d,max 0.5, u_dot_d,max 0.2, lambda 0.35, mu 0
  - name: a_mu
    section: "7.1.1 first tuning, tuning mu"
    scenario: path_a
    grid: {tuning.guidance.mu: [0.0, 0.02, 0.03]}
  - name: a_u_max
    section: "7.1.1 tuning u_d,max"
    scenario: path_a
    defaults: {duration_s: 600.0}
    grid: {tuning.guidance.u_max: [0.5, 0.1]}
  - name: a_a_max
    section: "7.1.1 tuning u_dot_d,max"
    scenario: path_a
    grid: {tuning.guidance.a_max: [0.2, 0.1]}
  - name: a_lambda
    section: "7.1.1 tuning lambda"
    scenario: path_a
    grid: {tuning.path_generator.lambda: [0.35, 1.5]}
  - name: a_lag
    section: "ch. 7 thruster lag T (0.4 s in the thesis)"
    scenario: path_a
    grid: {thruster_time_constant_s: [0.0, 0.2, 0.4, 0.8]}
  # ---- sec. 7.1.2, path B
  - name: b_cases
    section: "7.1.2 path B"
    scenario: path_b
    defaults: {duration_s: 600.0}
    runs:
      - {label: "first tuning (0.5, 0.2, mu 0)"}
      - label: "slow (0.1, 0.09, mu 0.02)"
        tuning: {guidance: {u_max: 0.1, a_max: 0.09, mu: 0.02}}
      - label: "stops (0.5, 0.1, mu 0.03), 3 s dwell"
        tuning: {guidance: {u_max: 0.5, a_max: 0.1, mu: 0.03, transition_speed_fraction: 0.0, dwell_s: 3.0}}
      - label: "slow down to 20 % (0.5, 0.1, mu 0.03)"
        tuning: {guidance: {u_max: 0.5, a_max: 0.1, mu: 0.03, transition_speed_fraction: 0.2}}
      - label: "lambda 5 (0.15, 0.1, mu 0.03)"
        tuning: {path_generator: {lambda: 5.0}, guidance: {u_max: 0.15, a_max: 0.1, mu: 0.03}}
      - label: "lambda 10 (0.15, 0.1, mu 0.03)"
        tuning: {path_generator: {lambda: 10.0}, guidance: {u_max: 0.15, a_max: 0.1, mu: 0.03}}
  # ---- sec. 7.2: u_d,max 0.2, u_dot_d,max 0.05, mu 0.02, lambda 0.8; model error (7.1)
  - name: robustness
    section: "7.2 model error alpha, integral action"
    scenario: robustness
    grid:
      model_error_alpha: [0.0, 0.5, -0.5]
      tuning.controller.Ki: [[0.0, 0.0, 0.0], [2.0, 2.0, 0.5]]
  # ---- the two update laws side by side: tracking (mu 0) and unit-tangent gradient (mu > 0),
  # each with and without integral action, on path A (first tuning) and the sec. 7.2 path
  - name: laws_a
    section: "6.4 update laws, path A first tuning"
    scenario: path_a
    grid:
      tuning.guidance.mu: [0.0, 0.02]
      tuning.controller.Ki: [[0.0, 0.0, 0.0], [2.0, 2.0, 0.5]]
  - name: laws_7_2
    section: "6.4 update laws, sec. 7.2 path, alpha +0.5"
    scenario: robustness
    grid:
      tuning.guidance.mu: [0.0, 0.02]
      tuning.controller.Ki: [[0.0, 0.0, 0.0], [2.0, 2.0, 0.5]]
