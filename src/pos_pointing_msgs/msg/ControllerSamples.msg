# The controller's record of a block of consecutive steps: the command of every step from
# start_step on, and the loop state (ControllerDiagnostics) of every diagnostics step, as
# arrays. One message per block instead of two per step; replay expands it back into
# per-step DriveCommand and ControllerDiagnostics messages.

std_msgs/Header header   # stamp: simulated time of start_step

# The run this message belongs to (the orchestrator's start signal gives it).
uint64 run_token

# Step of the first command; command i answers step start_step + i.
uint64 start_step
float64 step_period_s

# The commands, one element per step (DriveCommand's fields) [V].
float64[] u_x_v
float64[] u_y_v
bool[] saturated_x
bool[] saturated_y
uint8[] source

# Loop state at the steps listed in diagnostics_step (every diagnostics_every_steps-th
# step), one element per listed step unless stated: the health of the estimator
# (ControllerDiagnostics.HEALTH_*), the reference aimed at, r((k+1)*Ts) [rad], and the
# measurement used [rad]; the error is reference - measured, and u the step's command.
uint64[] diagnostics_step
uint8[] health
float64[] reference_x_rad
float64[] reference_y_rad
float64[] measured_x_rad
float64[] measured_y_rad

# The law's internal terms, term_count per listed step, named by term_layout.
float64[] terms
uint32 term_count
string term_layout

# Adaptive laws: parameter estimates, parameter_count per listed step, named by
# parameter_layout; the diagonal of the estimator's covariance, variance_count per listed
# step (one per regressor element: the outputs share the covariance); the covariance trace
# and the one-step prediction error per axis [rad]. Empty for laws without an estimator.
float64[] parameters
uint32 parameter_count
string parameter_layout
float64[] covariance_diagonal
uint32 variance_count
float64[] covariance_trace
float64[] prediction_error_x_rad
float64[] prediction_error_y_rad
# Inputs this node has refused in the run so far (a foreign token, a wrong step, a non-finite
# or out-of-range value ...), by kind, paired by index; the events say why, one by one.
string[] rejected_kinds
uint64[] rejected_counts
