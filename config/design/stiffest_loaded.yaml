model:
  source: {design: 'tr_m=0.002, alpha_deg=0, lf_m=0.001, tf_m=0.002', generator: python -m pos_design.design
      (make design), damping_ratio: 0.008 (assumed), tilt_mode: '346.21 Hz, 53.6 % of the static tilt',
    dominant_tilt_mode: '346.21 Hz, 53.6 % of the static tilt', design_name: stiffest}
  stage: {antenna_mounted: true}
  paths:
    xx: {dc_gain_urad_per_v: 63.2229837451533, natural_frequency_hz: 346.2105869454736, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 0.9029213927513748, natural_frequency_hz: 346.2105869454736, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 0.7833582784214087, natural_frequency_hz: 346.2105869454736, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 63.2229837451533, natural_frequency_hz: 346.2105869454736, damping_ratio: 0.008,
      delay_s: 0.0}
