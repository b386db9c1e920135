# stiffness_controller: Cartesian stiffness K -> joint stiffness k = B^-1 K B^-T -> actuator setpoints (eq 47).
# Load after arm.yaml (shared geometry and limb constants). SI units. `ros2 param describe` shows the ranges.
# cartesian_stiffness, joint_stiffness and home_pose default to values derived from arm.* when omitted:
# the passive stiffness K_act B B^T at home, K_act per limb, and arm.home_pose.
/**/stiffness_controller:
  ros__parameters:
    mode: cartesian_stiffness          # cartesian_stiffness | force | single_limb | passive
    stiffness_ramp_time: 0.5           # an accepted K, mode change or restart is blended in over this [s]
    preload_wrench: [0.0, 0.0, 0.0]    # force mode: wrench at home_pose [N, N, N m]
    stiffness_envelope: [0.01, 0.01, 0.05]  # K must be holdable within the stroke over +- this box [m, m, rad]
    input_timeout: 0.1                 # older limb_states are stale: hold the actuators, report ERROR [s]
    max_condition_number: 100.0        # above it, updates that stiffen the arm are refused
    symmetry_tolerance: 1.0e-6         # accepted |K_ij - K_ji| relative to max |K|
    max_limb_force: 2000.0             # limb_states with a larger |F_i| are dropped [N]
    status_rate: 50.0                  # controller_status and the stale-input check [Hz]
    max_target_speed: [0.05, 0.5]      # target_pose: equilibrium moves at most this fast [m/s, rad/s]
    max_wrench_rate: [50.0, 5.0]       # target_wrench: force-mode wrench changes at most this fast [N/s, N m/s]
    # Cartesian damping beside K (docs/damping.md): one or the other, never both.
    cartesian_damping: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # D, row-major, SI; zeros = K only
    damping_ratio: [-1.0, -1.0, -1.0]  # zeta per axis (x, y, theta) against the effective mass; < 0 = not used
