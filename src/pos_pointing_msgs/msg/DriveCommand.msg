# The controller's answer to the measurement of step k: the control signal applied by the
# plant over [k*Ts, (k+1)*Ts). One message per step on the lockstep critical path.

uint8 SOURCE_OPEN_LOOP = 0
uint8 SOURCE_PID = 1
uint8 SOURCE_MVSTC = 2

std_msgs/Header header   # stamp: simulated time of step k

# The run this message belongs to (the orchestrator's start signal gives it; 0 = none).
uint64 run_token

# Step index k this command answers.
uint64 step

# Control signal per axis [V], before the x10 high-voltage amplifier, after the
# controller's own saturation (the suite's range is [-5, +5] V).
float64 u_x_v
float64 u_y_v

# True when the controller's unsaturated output was outside its limits on that axis.
bool saturated_x
bool saturated_y

# Which control law produced the command (SOURCE_*).
uint8 source
