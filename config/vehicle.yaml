# Manta AUV vehicle description (Lundby 2019, ch. 3 and 4). Units: SI (kg, m, s, N, N*m, rad).
# Body frame base_link is FRD (x forward, y starboard, z down); world frame odom is NED.
# Matrices are row-major lists of rows; DOF order is surge, sway, heave, roll, pitch, yaw.

# Total mass matrix M = M_RB + M_A, eq. (4.7).
mass_matrix:
  - [23.48, 0.0,   0.0,   0.0,   0.0,   0.0]
  - [0.0,   23.48, 0.0,   0.0,   0.0,   0.0]
  - [0.0,   0.0,   69.66, 0.0,   0.0,   0.0]
  - [0.0,   0.0,   0.0,   2.66,  0.003, 0.015]
  - [0.0,   0.0,   0.0,   0.003, 2.73,  0.063]
  - [0.0,   0.0,   0.0,   0.015, 0.063, 2.03]

# Linear damping D, eq. (4.8). (D44 = 2*0.2*omega*M44 with omega = 5: the thesis's
# "5 Hz" is 5 rad/s in its own arithmetic.)
damping_matrix:
  - [11.74, 0.0,   0.0,   0.0,  0.0,  0.0]
  - [0.0,   11.74, 0.0,   0.0,  0.0,  0.0]
  - [0.0,   0.0,   13.93, 0.0,  0.0,  0.0]
  - [0.0,   0.0,   0.0,   5.32, 0.0,  0.0]
  - [0.0,   0.0,   0.0,   0.0,  5.46, 0.0]
  - [0.0,   0.0,   0.0,   0.0,  0.0,  2.03]

# Restoring (sec. 4.6): W = m g = 163.4 N and neutral buoyancy B = W.
weight_N: 163.4
buoyancy_N: 163.4
# Centre of gravity and centre of buoyancy in base_link [m]. The thesis takes r_g = 0 and
# r_b = [0, 0, -a] with the metacentric height a = z_g - z_b "not detected properly, highly
# metacentric stable". We choose a = 0.05 m: the buoyancy foam sits in the top plate and the
# battery and electronics pods low in the ~0.2 m tall frame. With M44 = 2.66 kg m^2 this gives a
# roll natural frequency sqrt(a W / M44) = 1.75 rad/s and a relative damping of 0.57. (The
# omega = 5 rad/s used for D44 would need a = 0.41 m, which does not fit inside the hull.)
center_of_gravity_m: [0.0, 0.0, 0.0]
center_of_buoyancy_m: [0.0, 0.0, -0.05]

thrusters:
  # Thrust configuration matrix T (sec. 3.3), 6 x 8: column j maps the force of thruster j
  # [N] to the body wrench [X, Y, Z, K, M, N]. Thrusters are numbered 0-7 by column.
  configuration_matrix:
    - [ 0.7,  0.0,  0.0, -0.7, -0.7,  0.0,  0.0,  0.7]
    - [-0.7,  0.0,  0.0, -0.7,  0.7,  0.0,  0.0,  0.7]
    - [ 0.0,  1.0,  1.0,  0.0,  0.0,  1.0,  1.0,  0.0]
    - [ 0.0,  0.1,  0.1,  0.0,  0.0, -0.1, -0.1,  0.0]
    - [ 0.0, -0.1,  0.1,  0.0,  0.0,  0.1, -0.1,  0.0]
    - [-0.3,  0.0,  0.0,  0.3, -0.3,  0.0,  0.0,  0.3]
  # T200 at 12 V, table 3.1: 3.55 kgf forward, 3.0 kgf reverse.
  force_max_N: 34.8
  force_min_N: -29.4
  # First-order lag of the thruster response (ch. 7: T = 0.4 s, "conservative").
  time_constant_s: 0.4
  # The ESCs (vortex-thruster-interface): forces -> pulse widths through the T200 curve at the
  # supply voltage (config/t200_curve.yaml: BlueRobotics' September 2019 performance data; at
  # 12 V it reaches +36.42 / -28.60 N, the allocator's limits above are the thesis's 34.8 /
  # -29.4 N, so -29.4 N is held at -28.60 N there).
  interface:
    thrust_curve: t200_curve.yaml
    deadband_us: 25               # BlueRobotics Basic ESC: no rotation within 1500 +- 25 us
    pwm_min_us: [1100, 1100, 1100, 1100, 1100, 1100, 1100, 1100]
    pwm_max_us: [1900, 1900, 1900, 1900, 1900, 1900, 1900, 1900]
    # +1: pulses above 1500 us push along the thruster's column of T; -1: the propeller or the
    # motor wiring is reversed (pulses mirrored about 1500 us). Set from a thruster test.
    direction: [1, 1, 1, 1, 1, 1, 1, 1]
    pwm_offset_us: [0, 0, 0, 0, 0, 0, 0, 0]   # per-ESC trim of every non-neutral pulse [us]
    esc_channel: [0, 1, 2, 3, 4, 5, 6, 7]     # output position of thruster j on /thrusters/pwm

# Hull for the closest-approach and collision report of vortex-sil (vortex_sim/shapes.py Hull):
# the thesis approximates the Manta as an octagon of diameter 2a = 0.72 m and thickness
# b = 0.16 m (sec. 4.3.2) and as an oblate spheroid of semi-axes 0.36 m and 0.08 m (sec.
# 4.3.1); we take a disc of that diameter and thickness with a rounded rim (the flat disc of
# radius 0.28 m swept by a sphere of radius 0.08 m), centred on base_link, tilting with the
# vehicle. Thrusters and handles that stick out are not in it.
hull:
  radius_m: 0.36
  thickness_m: 0.16
  source: "Lundby 2019, sec. 4.3.1-4.3.2: octagon 2a = 0.72 m, b = 0.16 m"

# The cameras' detection zones (sec. 5.2.1): the front camera sees to front_range_m (3-D) within
# +-front_half_angle_deg of the surge axis (horizontal bearing), the bottom camera within
# bottom_radius_m (horizontal) below the vehicle, both rate_hz frames a second. The perception
# emulator, the mission manager and its world model take these as their defaults
# (vortex_common/cameras.py; a scenario's perception block overrides them for a run).
cameras:
  front_range_m: 5.0
  front_half_angle_deg: 20.0
  bottom_radius_m: 5.0
  rate_hz: 10.0
