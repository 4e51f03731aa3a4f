# Plant simulator (pos_plant_sim/plant_node): the suite's default stage, the unloaded stage
# of Shao et al. 2020 — Eq. 27 dynamics discretised exactly (ZOH) at the experiment's Ts,
# about 13 % PZT hysteresis at full stroke, and differential laser sensors giving
# 0.71 urad rms tilt noise (sqrt(2) * 15 nm / 30 mm). Every parameter is listed;
# see pos_plant_sim/parameters.py for ranges. Disturbances are off.
/**/plant:
  ros__parameters:
    # Drive chain: u in [-5, +5] V, x10 amplifier, stacks at 60 V +/- 10 u in 0..120 V.
    u_limit_v: 5.0
    amplifier_gain: 10.0
    amplifier_bandwidth_hz: 0.0        # 0 = ideal amplifier
    amplifier_slew_rate_v_per_s: 0.0   # 0 = unlimited
    bias_voltage_v: 60.0
    stack_voltage_max_v: 120.0
    # Command-to-stage latency (whole periods and a fraction; docs/stage.md): 0 = none.
    drive_delay_s: 0.0
    # Hysteresis of each stack: none, bouc_wen or prandtl_ishlinskii, calibrated so a
    # quasi-static full-stroke cycle has this ratio and keeps Eq. 27's average gain.
    # Measured through the plant (docs/stage.md): Bouc-Wen 13.0 % full / 8.1 % at +/-20 % stroke;
    # Prandtl-Ishlinskii 13.0 % / 3.3 %.
    hysteresis_model: bouc_wen
    hysteresis_ratio: 0.13
    bouc_wen:
      beta: 2.0
      gamma: 0.5
      reversal_deadband_v: 0.5         # keeps the state under u chatter; 0 = classic model
    prandtl_ishlinskii:
      operators: 20
    creep_per_decade: 0.0              # 0 = off; 0.01-0.02 is typical of PZT stacks
    creep_min_time_s: 0.01
    creep_max_time_s: 100.0
    # Differential laser sensors, two per axis.
    sensor_baseline_m: 0.03
    sensor_standoff_m: 0.002
    sensor_noise_rms_m: 1.5e-8         # per reading
    sensor_quantization_m: 1.0e-9
    sensor_delay_steps: 0
    # Antenna load (970 g): tilt modes at 87 Hz; < 0 = never mounted, 0 = from the start.
    antenna_load_at_s: -1.0
    loaded_frequency_hz: 87.0
    # Model uncertainty: factors on each path's DC gain, natural frequency and damping ratio
    # (paths xx, xy, yx, yy; 1 = Eq. 27), and a seeded random factor within +/- p % on all 12.
    path_gain_scale: [1.0, 1.0, 1.0, 1.0]
    path_frequency_scale: [1.0, 1.0, 1.0, 1.0]
    path_damping_scale: [1.0, 1.0, 1.0, 1.0]
    model_perturbation_percent: 0.0
    # Base vibration as an equivalent tilt (reaction-wheel harmonics and broadband noise).
    vibration_tone_frequencies_hz: [50.0, 100.0, 150.0]
    vibration_tone_amplitudes_x_urad: [0.0, 0.0, 0.0]
    vibration_tone_amplitudes_y_urad: [0.0, 0.0, 0.0]
    vibration_noise_rms_urad: 0.0
    vibration_noise_band_hz: [1.0, 200.0]
    progress_every_steps: 1000         # RUNNING status period [steps]
    chunk_steps: 1000                  # steps per PlantSamples message of the recording
    clock_every_steps: 10              # /clock at 1 kHz of simulated time
