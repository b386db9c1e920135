# arm_markers: limb_states (+ controller_status, stiffness_estimate) -> arm_markers (visualization_msgs/MarkerArray).
# Load after arm.yaml (shared geometry and limb constants). Every value is read at start-up.
/**/arm_markers:
  ros__parameters:
    frame_id: arm_base          # frame of the markers
    diagnostics_period: 1.0     # /diagnostics report period [s]
    publish_rate: 30.0          # [Hz]
    input_timeout: 0.5          # no limb_states this long: DELETEALL [s]
    status_timeout: 1.0         # controller_status / stiffness_estimate older than this are not drawn [s]
    force_range: 0.0            # |F| drawn full red (compression) / blue (extension); 0 = K_act x half stroke [N]
    force_scale: 0.005          # external force arrow length per newton [m/N]
    moment_scale: 0.5           # moment arc angle per newton metre [rad/(N m)]
    stiffness_scale: 3.0e-5     # force-ellipse semi-axis per N/m of eigenvalue of K_tt [m/(N/m)]
    deflection_scale: 5.0       # drawn spring shortening per metre of compression [1]
    line_width: 0.006           # limb line width [m]
