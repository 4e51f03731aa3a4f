model:
  source: {design: 'tr_m=0.0005, alpha_deg=0, lf_m=0.003, tf_m=0.0005', generator: python -m pos_design.design
      (make design), damping_ratio: 0.008 (assumed), tilt_mode: '901.81 Hz, 95.6 % of the static tilt',
    dominant_tilt_mode: '901.81 Hz, 95.6 % of the static tilt', design_name: widest}
  stage: {antenna_mounted: false}
  paths:
    xx: {dc_gain_urad_per_v: 78.11914525095034, natural_frequency_hz: 901.8070348699281, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.1156614770801971, natural_frequency_hz: 901.8070348699281, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 0.9679277299250792, natural_frequency_hz: 901.8070348699281, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 78.11914525095034, natural_frequency_hz: 901.8070348699281, damping_ratio: 0.008,
      delay_s: 0.0}
