# Stiffness identified from measured motion and wrench over a time window (least squares).

std_msgs/Header header

# Identified K, row-major (x, y, theta) [N/m, N/rad, N*m/rad]; NaN when valid is false.
float64[9] stiffness
# Standard error of each entry of stiffness, same layout and units.
float64[9] stderr

# RMS of the wrench residual of the fit [N for forces and N*m for the moment, stacked].
float64 residual_rms

# Samples used and the window they span.
uint32 samples
builtin_interfaces/Time window_start
builtin_interfaces/Time window_end

# Singular values of the centred displacement regressor, one per direction, in SI
# (RMS motion: m, m, rad). Small values mean that direction was not excited.
float64[3] excitation

# False when the window does not support an estimate; message then says why.
bool valid
string message
