# Geometry and limb constants of the compliant arm, shared by every node (ROS 2 parameter file).
# Default: the square arm of side a = 0.508 m with the limb constants of Sugar & Kumar (2002), in SI.
# Limb i joins ground_pivots[i] (arm_base frame) to moving_pivots[i] (end-effector frame: origin at the
# reference point, x along the moving link P2 -> P1). Limbs share a pivot by listing equal coordinates.
/**:
  ros__parameters:
    arm:
      ground_pivots: [0.508, 0.0, 0.508, 0.0, 0.0, 0.0]     # limb i ground pivot (x, y) in arm_base [m]
      moving_pivots: [0.254, 0.0, -0.254, 0.0, -0.254, 0.0] # limb i moving pivot (x, y) in the end-effector frame [m]
      home_pose: [0.254, 0.508, 0.0]                        # X = (x, y, theta) [m, m, rad]
      spring_stiffness: [1751.0, 1751.0, 1751.0]            # K_act [N/m]
      free_length: [0.508, 0.7184204896855323, 0.508]       # d [m]: l = r + d at zero force; r = 0 at home
      stroke: [-0.05, 0.05]                                 # actuator position r limits [m]
      max_speed: 0.25                                       # actuator speed limit [m/s]
      end_mass: 0.63            # m1 [kg]
      bearing_damping: 9.33     # b1 [N s/m]
      servo_mass: 1.81          # m2 [kg]
      servo_damping: 298.0      # b2 [N s/m]
      servo_stiffness: 41223.0  # K2 [N/m]
      effector_mass: 0.5        # rigid end effector (not in the paper; assumption) [kg]
      effector_inertia: 0.01    # about the reference point (assumption) [kg m^2]
      encoder_resolution: 5.08e-6  # 5000 counts/inch [m]
