# A Cartesian stiffness command or record: the arm should behave as dW = K dX about home_pose,
# where W is the external wrench on the end effector (arm_base frame, reference point) and
# X = (x, y, theta) its pose (Sugar & Kumar 2002, eq 33).

std_msgs/Header header

# K, row-major, rows and columns in (x, y, theta) order.
# Units: [N/m, N/m, N/rad; N/m, N/m, N/rad; N, N, N*m/rad] (entries x-theta in N/rad, theta-x in N).
float64[9] stiffness

# Preload: the external wrench held at home_pose (f_des of eq 47 mapped to Cartesian space)
# [N, N, N*m].
float64[3] preload_wrench

# Pose the stiffness acts about (x [m], y [m], theta [rad]) in arm_base.
float64[3] home_pose
