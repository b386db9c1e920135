# stiffness_estimator: the achieved Cartesian stiffness, fitted live from limb_states by least squares.
# Load after arm.yaml. SI units.
# Defaults chosen on the simulated arm under operator motion (0.3/0.5/0.7 Hz), Table 1 K's: a 4 s window
# with the damping term is within 0.4 % of K; without the damping term (the limbs' bearing damping and the
# servo lag look like damping) the same window is up to 13 % off, and a 2 s window is often not excited enough.
/**/stiffness_estimator:
  ros__parameters:
    window_s: 4.0                      # sliding window fitted [s]; shorter ones bias K (see above)
    publish_rate: 10.0                 # stiffness_estimate rate [Hz]
    min_motion: [1.0e-3, 1.0e-3, 1.0e-3]  # RMS motion needed per direction (x, y, theta) [m, m, rad]
    min_samples: 50                    # fewest samples for an estimate
    fit_damping: true                  # also fit a damping term dW = K dX + D dXdot
    max_samples: 20000                 # sample buffer capacity
    input_queue: 1000                  # limb_states held between fits (1 s at 1 kHz)
