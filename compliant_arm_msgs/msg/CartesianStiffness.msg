# A Cartesian stiffness (impedance) command or record: the arm should behave as dW = K dX + D dX/dt
# about home_pose, where W is the external wrench on the end effector (arm_base frame, reference
# point) and X = (x, y, theta) its pose (Sugar & Kumar 2002, eq 33, with the damping D beside K).

std_msgs/Header header

# K, row-major, rows and columns in (x, y, theta) order.
# Units: [N/m, N/m, N/rad; N/m, N/m, N/rad; N, N, N*m/rad] (entries x-theta in N/rad, theta-x in N).
float64[9] stiffness

# Preload: the external wrench held at home_pose (f_des of eq 47 mapped to Cartesian space)
# [N, N, N*m].
float64[3] preload_wrench

# Pose the stiffness acts about (x [m], y [m], theta [rad]) in arm_base.
float64[3] home_pose

# Cartesian damping D, row-major, rows and columns in (x, y, theta) order, like stiffness: 9 values,
# or none. Units: [N*s/m, N*s/m, N*s/rad; N*s/m, N*s/m, N*s/rad; N*s, N*s, N*m*s/rad].
# Empty (the default): keep the D in force (cartesian_damping or damping_ratio), as a K-only command.
# 9 values: validated and ramped exactly like the cartesian_damping parameter (symmetric, positive
# semi-definite, achievable at this K; a refusal names the largest acceptable scale), in the same
# atomic update as K; they replace a damping_ratio in force (which is then unset, [-1, -1, -1]).
# Any other count is refused. Zeros remove the added damping.
float64[] damping
