# limb_driver: simulated series-elastic limbs, mechanism and environment (compliant_arm_sim).
# Load together with compliant_arm_control/config/arm.yaml (the shared arm.* geometry and limb constants).
# SI units. environment.*, clamp.*, contact.*, operator.*, base_error.* can be changed at run time.
/**/limb_driver:
  ros__parameters:
    rate: 1000.0                 # simulation step and limb_states rate [Hz]
    substeps: 1                  # RK4 substeps per step (raise for stiffer environments)
    pose_rate: 100.0             # ground truth sim/ee_pose [Hz]
    diagnostics_period: 1.0      # /diagnostics [s]
    max_catch_up_steps: 5        # steps run back to back after a stall; longer stalls are skipped
    frame_id: arm_base
    environment:
      mode: free                 # free | clamped | contact | operator | base_error
    clamp:
      use_current_pose: true     # clamp where the end effector is when the mode starts
      pose: [0.254, 0.508, 0.0]  # else here [m, m, rad]
    contact:                     # unilateral wall: f = max(0, k pen - c pen') per point along the normal
      wall_point: [0.254, 0.518] # a point of the wall in arm_base [m] (1 cm in front of home)
      wall_normal: [0.0, -1.0]   # towards the free side
      points: [0.254, 0.0, -0.254, 0.0]  # touching points, end-effector frame (the moving pivots) [m]
      stiffness: 20000.0         # per point [N/m]
      damping: 20.0              # per point [N s/m]
    operator:                    # a hand moving the end effector ("the arm is moved in three directions")
      # center: defaults to arm.home_pose [m, m, rad]
      amplitude: [0.005, 0.005, 0.02]          # [m, m, rad]
      frequency: [0.3, 0.5, 0.7]               # per axis [Hz]
      profile: sine                            # sine | ramps (triangles along x, then y, then theta)
      coupling_stiffness: [100000.0, 100000.0, 5000.0]  # grip [N/m, N/m, N m/rad]
      coupling_damping: [600.0, 600.0, 30.0]            # [N s/m, N s/m, N m s/rad]
      fade_in: 0.5                             # [s]
      rigid: false                             # true: pose follows the trajectory exactly
    base_error:                  # world-fixed fixture held while the mobile base is off by `pose`
      pose: [0.01, -0.005, 0.02]               # base pose error [m, m, rad]
      ramp_time: 1.0                           # [s]
      coupling_stiffness: [100000.0, 100000.0, 5000.0]  # grasp [N/m, N/m, N m/rad]
      coupling_damping: [600.0, 600.0, 30.0]            # [N s/m, N s/m, N m s/rad]
      amplitude: [0.0, 0.0, 0.0]               # moving error about `pose`, per axis [m, m, rad]
      frequency: [0.2, 0.3, 0.25]              # of that motion [Hz]
    sensor:
      noise_length: 0.0          # std of the length encoder noise [m]
      noise_deflection: 0.0      # std of the spring-deflection encoder noise [m]
      seed: 0
      velocity_cutoff: 50.0      # low-pass on the differentiated length [Hz]
