model:
  source: {design: 'tr_m=0.001625, alpha_deg=11.25, lf_m=0.001, tf_m=0.0016342', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '4428.9 Hz, 96.0
      % of the static tilt', dominant_tilt_mode: '4428.9 Hz, 96.0 % of the static tilt', design_name: grid_31}
  stage: {antenna_mounted: false}
  paths:
    xx: {dc_gain_urad_per_v: 93.70182870775776, natural_frequency_hz: 4428.919592913652, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.3382061501747025, natural_frequency_hz: 4428.919592913652, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 1.1610034654062633, natural_frequency_hz: 4428.919592913652, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 93.70182870775776, natural_frequency_hz: 4428.919592913652, damping_ratio: 0.008,
      delay_s: 0.0}
