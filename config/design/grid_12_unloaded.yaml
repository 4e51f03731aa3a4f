model:
  source: {design: 'tr_m=0.000875, alpha_deg=22.5, lf_m=0.001, tf_m=0.0016342', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '3953.8 Hz, 96.1
      % of the static tilt', dominant_tilt_mode: '3953.8 Hz, 96.1 % of the static tilt', design_name: grid_12}
  stage: {antenna_mounted: false}
  paths:
    xx: {dc_gain_urad_per_v: 138.02812767428605, natural_frequency_hz: 3953.813123808085, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.9712538367518129, natural_frequency_hz: 3953.813123808085, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 1.7102241948039674, natural_frequency_hz: 3953.813123808085, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 138.02812767428605, natural_frequency_hz: 3953.813123808085, damping_ratio: 0.008,
      delay_s: 0.0}
