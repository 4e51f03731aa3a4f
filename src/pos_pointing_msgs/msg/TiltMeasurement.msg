# What the differential laser sensors report at one step (the controller's feedback).
# The plant's true state is on a separate topic (PlantTruth), so analysis can tell sensor
# error from tracking error.

std_msgs/Header header   # stamp: simulated time of the sample, step * Ts

# Step index k of the lockstep loop (t = k * Ts).
uint64 step

# Measured tilt about +x and +y from the differential readings [rad].
float64 theta_x_rad
float64 theta_y_rad

# Raw readings of the displacement sensors [m], in the order given by sensor_layout
# (by default "x_a,x_b,y_a,y_b": two sensors per axis at -L/2 and +L/2 from the pivot).
float64[] sensor_displacement_m
string sensor_layout
