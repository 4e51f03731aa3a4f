# The controller's loop state at step k, in the spirit of pid_controller's controller_state.

uint8 HEALTH_OK = 0
uint8 HEALTH_DEGRADED = 1
uint8 HEALTH_FALLBACK = 2
uint8 HEALTH_FAILED = 3

std_msgs/Header header   # stamp: simulated time of step k

uint64 step

# Control law in use this step (DriveCommand.SOURCE_*), and health of the estimator.
uint8 source
uint8 health

# Reference the controller aims at (r((k+1)*Ts)) [rad], the measured tilt it used [rad],
# and the controller error = reference - measured [rad].
float64 reference_x_rad
float64 reference_y_rad
float64 measured_x_rad
float64 measured_y_rad
float64 error_x_rad
float64 error_y_rad

# Control signal issued [V] (same as DriveCommand).
float64 u_x_v
float64 u_y_v

# Internal terms of the control law, flattened, named by term_layout, e.g.
# "p_x,i_x,d_x,p_y,i_y,d_y" for PID (each [V]).
float64[] terms
string term_layout

# Adaptive controllers: current parameter estimates, named by parameter_layout
# (e.g. "row_x:g0[2],g1[2],b0[2],b1[2];row_y:..."), the covariance diagonal in the same
# order, the covariance trace, and the one-step prediction error per axis [rad].
float64[] parameters
string parameter_layout
float64[] covariance_diagonal
float64 covariance_trace
float64 prediction_error_x_rad
float64 prediction_error_y_rad
