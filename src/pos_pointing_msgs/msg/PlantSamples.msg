# The plant's record of a block of consecutive steps: the true state and the measurement of
# every step from start_step on, as arrays (one element per step unless stated). This is
# what the recording holds: one message per block instead of two per step, so recording
# costs the lockstep loop almost nothing. Replay expands it back into per-step PlantTruth
# and TiltMeasurement messages.

std_msgs/Header header   # stamp: simulated time of start_step

# The run this message belongs to (the orchestrator's start signal gives it).
uint64 run_token

# Step of the first sample; sample i is step start_step + i at (start_step + i) * Ts.
uint64 start_step
float64 step_period_s

# True tilt about +x and +y [rad] (base vibration included) and the stage's tilt rate
# [rad/s].
float64[] theta_x_rad
float64[] theta_y_rad
float64[] omega_x_rad_s
float64[] omega_y_rad_s

# Control signal the plant applied over the previous step [V] (after its own saturation).
float64[] u_applied_x_v
float64[] u_applied_y_v

# Voltage across each PZT stack [V], 4 per step in the order FM-1, FM-2 (tilt about x),
# FM-3, FM-4 (tilt about y).
float64[] stack_voltage_v

# Hysteresis state of the stacks, hysteresis_size values per step, named by
# hysteresis_layout (e.g. "bouc_wen:w[4],nu_w[4]"); empty when hysteresis is off.
float64[] hysteresis_state
uint32 hysteresis_size
string hysteresis_layout

# True while the antenna is mounted (loaded-stage dynamics in effect).
bool[] antenna_loaded

# Equivalent base-vibration tilt included in theta [rad].
float64[] disturbance_x_rad
float64[] disturbance_y_rad

# The measurement of each step, as TiltMeasurement carries it [rad], and the raw readings
# of the four displacement sensors [m], 4 per step in sensor_layout order.
float64[] measured_x_rad
float64[] measured_y_rad
float64[] sensor_displacement_m
string sensor_layout
# Inputs this node has refused in the run so far (a foreign token, a wrong step, a non-finite
# or out-of-range value ...), by kind, paired by index; the events say why, one by one.
string[] rejected_kinds
uint64[] rejected_counts

# Deadlines of a real-time run (pos_realtime's loop node), one element per step; EMPTY in
# lockstep runs (and absent in recordings made before them): how long after its deadline
# t0 + k Ts the step's I/O began [ns], and whether its drive was written after its period
# ended (t0 + (k+1) Ts).
int64[] lateness_ns
bool[] missed
# The loop's own I/O latency of each step [ns]: from its I/O begun (the sensors read; with the
# remote stage, its sample received) to its drive written (the command sent); so missed is
# lateness_ns + io_latency_ns > P, the paced period Ts / pace (and a remote step whose sample
# never came is missed whatever its stamps). Empty as lateness_ns is (and in recordings made
# before it).
int64[] io_latency_ns
