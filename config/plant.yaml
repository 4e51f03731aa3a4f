# Plant simulator (pos_plant_sim/plant_node): the unloaded stage of Shao et al. 2020,
# Eq. 27 dynamics discretised exactly (ZOH) at the Ts the experiment gives.
plant:
  ros__parameters:
    u_limit_v: 5.0              # control-signal saturation per axis [V]
    amplifier_gain: 10.0        # high-voltage amplifier [V/V]
    bias_voltage_v: 60.0        # PZT stack bias [V]
    stack_voltage_max_v: 120.0  # PZT stack upper limit [V]
    hysteresis_model: none      # PZT hysteresis (models come with the plant issue)
    sensor_baseline_m: 0.03     # distance between the two sensors of an axis [m]
    sensor_standoff_m: 0.002    # nominal sensor-to-plate gap [m]
    progress_every_steps: 1000  # RUNNING status period [steps]
