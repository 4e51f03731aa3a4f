model:
  source: {design: 'tr_m=0.00125, alpha_deg=22.5, lf_m=0.001, tf_m=0.0016342', generator: python -m
      pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '236.75 Hz, 22.7
      % of the static tilt', dominant_tilt_mode: '896.91 Hz, 77.3 % of the static tilt', design_name: grid_22}
  stage: {antenna_mounted: true}
  paths:
    xx: {dc_gain_urad_per_v: 109.76196567474096, natural_frequency_hz: 236.75248584880669, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.5675695933247258, natural_frequency_hz: 236.75248584880669, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 1.3599950425260705, natural_frequency_hz: 236.75248584880669, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 109.76196567474096, natural_frequency_hz: 236.75248584880669, damping_ratio: 0.008,
      delay_s: 0.0}
