model:
  source: {design: 'tr_m=0.001625, alpha_deg=33.75, lf_m=0.001, tf_m=0.0016342', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '281.08 Hz, 14.3
      % of the static tilt', dominant_tilt_mode: '1193.7 Hz, 85.7 % of the static tilt', design_name: grid_33}
  stage: {antenna_mounted: true}
  paths:
    xx: {dc_gain_urad_per_v: 78.021804690583, natural_frequency_hz: 281.07634102228855, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.1142713042485517, natural_frequency_hz: 281.07634102228855, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 0.9667216411062203, natural_frequency_hz: 281.07634102228855, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 78.021804690583, natural_frequency_hz: 281.07634102228855, damping_ratio: 0.008,
      delay_s: 0.0}
