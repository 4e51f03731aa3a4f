# The simulated stage's true state at step k (not observable on hardware).

std_msgs/Header header   # stamp: simulated time of step k

uint64 step

# True tilt about +x and +y [rad] and tilt rate [rad/s].
float64 theta_x_rad
float64 theta_y_rad
float64 omega_x_rad_s
float64 omega_y_rad_s

# Control signal the plant applied over the previous step [V], after the plant's own
# input saturation (the value that drove the stage into this state).
float64 u_applied_x_v
float64 u_applied_y_v

# Voltage across each PZT stack [V], in the order FM-1, FM-2 (tilt about x),
# FM-3, FM-4 (tilt about y).
float64[] stack_voltage_v

# Internal state of the hysteresis model of each stack, flattened; its meaning is given
# by hysteresis_layout, e.g. "bouc_wen:w[4],nu_w[4]" or "prandtl_ishlinskii:z[4x19]"; empty when
# hysteresis is off.
float64[] hysteresis_state
string hysteresis_layout

# True while the antenna load is mounted (loaded-stage dynamics in effect).
bool antenna_loaded

# Equivalent base-vibration tilt [rad] included in theta (0 with disturbances off), so an
# analysis can tell disturbance rejection from tracking; omega is the stage's own rate.
float64 disturbance_x_rad
float64 disturbance_y_rad
