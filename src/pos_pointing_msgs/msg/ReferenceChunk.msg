# A block of future setpoints for the tilt loop, published ahead of the plant so the
# reference is never on the lockstep critical path.
#
# Sample i of this chunk is the reference for step (start_step + i), i.e. for simulated
# time (start_step + i) * step_period_s. header.stamp is that time for i = 0.

std_msgs/Header header

# The run this message belongs to (the orchestrator's start signal gives it; 0 = none).
uint64 run_token

# Index of the step the first sample belongs to.
uint64 start_step

# Sampling period of the samples [s] (the loop period Ts).
float64 step_period_s

# Reference tilt about +x and +y for each step [rad]; both arrays have the same length.
float64[] theta_x_rad
float64[] theta_y_rad
