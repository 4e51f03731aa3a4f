model:
  source: {design: 'tr_m=0.0005, alpha_deg=7.16099, lf_m=0.001, tf_m=0.00162743', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '97.536 Hz, 55.2
      % of the static tilt', dominant_tilt_mode: '97.536 Hz, 55.2 % of the static tilt', design_name: optimum}
  stage: {antenna_mounted: true}
  paths:
    xx: {dc_gain_urad_per_v: 293.91137187841053, natural_frequency_hz: 97.53628389162395, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 4.1975061840112184, natural_frequency_hz: 97.53628389162395, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 3.641680487767176, natural_frequency_hz: 97.53628389162395, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 293.91137187841053, natural_frequency_hz: 97.53628389162395, damping_ratio: 0.008,
      delay_s: 0.0}
