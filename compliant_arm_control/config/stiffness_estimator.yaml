# stiffness_estimator: the achieved Cartesian stiffness, fitted live from ee_pose / ee_wrench by least squares.
# Load after arm.yaml. SI units.
/**/stiffness_estimator:
  ros__parameters:
    window_s: 2.0                      # sliding window fitted [s]
    publish_rate: 10.0                 # stiffness_estimate rate [Hz]
    min_motion: [1.0e-3, 1.0e-3, 1.0e-3]  # RMS motion needed per direction (x, y, theta) [m, m, rad]
    min_samples: 50                    # fewest samples for an estimate
    fit_damping: false                 # also fit a damping term dW = K dX + D dXdot
    max_samples: 20000                 # sample buffer capacity
