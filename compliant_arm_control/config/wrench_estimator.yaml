# wrench_estimator: limb_states -> ee_pose (forward kinematics, eq 1–5) and ee_wrench (-B F, eq 41).
# Load after arm.yaml (shared geometry and limb constants).
/**/wrench_estimator:
  ros__parameters:
    frame_id: arm_base                 # frame of ee_pose and ee_wrench
    diagnostics_period: 1.0            # /diagnostics report period [s]
    batch_period: 0.01                 # publish the queued samples every 10 ms; 0 = as each arrives [s]
