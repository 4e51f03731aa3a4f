# What the differential laser sensors report at step k: the controller's feedback, one
# message per step on the lockstep critical path. The raw readings of the four sensors and
# the plant's true state go to the recording in PlantSamples (a block of steps per message).

std_msgs/Header header   # stamp: simulated time of the sample, step * Ts

# The run this message belongs to (the orchestrator's start signal gives it; 0 = none).
uint64 run_token

# Step index k of the lockstep loop (t = k * Ts).
uint64 step

# Measured tilt about +x and +y from the differential readings [rad].
float64 theta_x_rad
float64 theta_y_rad
