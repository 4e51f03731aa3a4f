model:
  source: {design: 'tr_m=0.001625, alpha_deg=22.5, lf_m=0.001, tf_m=0.0016342', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '291.75 Hz, 23.3
      % of the static tilt', dominant_tilt_mode: '1038.1 Hz, 76.4 % of the static tilt', design_name: grid_32}
  stage: {antenna_mounted: true}
  paths:
    xx: {dc_gain_urad_per_v: 91.43939731412854, natural_frequency_hz: 291.753117869237, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.3058951521178175, natural_frequency_hz: 291.753117869237, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 1.1329710275715685, natural_frequency_hz: 291.753117869237, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 91.43939731412854, natural_frequency_hz: 291.753117869237, damping_ratio: 0.008,
      delay_s: 0.0}
