# Status of the Cartesian stiffness controller (Sugar & Kumar 2002, section 3.2), published
# at a lower rate than the control loop.

std_msgs/Header header

# One of: cartesian_stiffness, force, single_limb, passive, hold.
string mode

# Last accepted Cartesian stiffness K, row-major (x, y, theta) [N/m, N/rad, N*m/rad] (eq 33).
float64[9] target_stiffness
# Stiffness applied in this cycle (differs from target_stiffness while an update is ramped in).
float64[9] applied_stiffness
# Joint stiffness k = B^-1 K B^-T, row-major, limbs 1..3 [N/m] (eq 34).
float64[9] joint_stiffness
# Last accepted Cartesian damping D beside K (from cartesian_damping or damping_ratio; zeros when no
# damping is added), row-major (x, y, theta) [N*s/m, N*s/rad; N*s, N*m*s/rad]. Ramped in over
# stiffness_ramp_time like K; delivered exactly at the equilibrium pose (docs/damping.md).
float64[9] target_damping

# Actuator setpoints r_des sent to the servos [m] (eq 47).
float64[3] actuator_setpoints
# Measured limb lengths l_i [m].
float64[3] limb_lengths
# Measured limb forces F_i [N], positive when the spring is compressed (eq 23).
float64[3] limb_forces

# Condition number of the force transmission matrix B at the current pose (2-norm, unitless).
float64 condition_number

# True where the setpoint was clamped to the actuator stroke / speed limit in this cycle.
bool[3] stroke_saturated
bool[3] speed_saturated

# True while limb_states are older than the input timeout (actuators held).
bool input_stale

# Control cycles run and malformed limb_states dropped since start.
uint64 cycles
uint64 dropped_inputs

# Empty when healthy; otherwise a sentence saying what is wrong.
string fault

# Streamed targets (topics target_pose, target_wrench). The equilibrium pose X_o the stiffness acts
# about in this cycle (l_o of eq 47; x [m], y [m], theta [rad]) moves toward target_pose at
# max_target_speed; the force-mode wrench in effect [N, N, N*m] moves toward target_wrench at
# max_wrench_rate. Without streams they are home_pose and preload_wrench.
float64[3] equilibrium_pose
float64[3] target_pose
float64[3] preload_wrench
float64[3] target_wrench

# Per streamed topic: messages accepted and refused since start, and the last refusal's reason
# (empty if none): a topic cannot answer its publisher, so this is where a refusal is seen.
# A topic is validated at most every 10 ms; the messages a faster stream sends in between are
# superseded by the latest one, not validated.
uint64 target_pose_accepted
uint64 target_pose_refused
uint64 target_pose_superseded
string target_pose_last_refusal
uint64 target_wrench_accepted
uint64 target_wrench_refused
uint64 target_wrench_superseded
string target_wrench_last_refusal
uint64 stiffness_command_accepted
uint64 stiffness_command_refused
uint64 stiffness_command_superseded
string stiffness_command_last_refusal
