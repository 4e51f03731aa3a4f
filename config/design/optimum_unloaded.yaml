model:
  source: {design: 'tr_m=0.0005, alpha_deg=7.16099, lf_m=0.001, tf_m=0.00162743', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '450 Hz, 20.4
      % of the static tilt', dominant_tilt_mode: '1520 Hz, 79.5 % of the static tilt', design_name: optimum}
  stage: {antenna_mounted: false}
  paths:
    xx: {dc_gain_urad_per_v: 293.91137187841053, natural_frequency_hz: 450.00000098805054, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 4.1975061840112184, natural_frequency_hz: 450.00000098805054, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 3.641680487767176, natural_frequency_hz: 450.00000098805054, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 293.91137187841053, natural_frequency_hz: 450.00000098805054, damping_ratio: 0.008,
      delay_s: 0.0}
