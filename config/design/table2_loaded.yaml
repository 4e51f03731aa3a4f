model:
  source: {design: 'tr_m=0.00116, alpha_deg=10.36, lf_m=0.00256, tf_m=0.0005', generator: python -m
      pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '170.76 Hz, 22.1
      % of the static tilt', dominant_tilt_mode: '580.59 Hz, 77.9 % of the static tilt', design_name: table2}
  stage: {antenna_mounted: true}
  paths:
    xx: {dc_gain_urad_per_v: 128.4176603165836, natural_frequency_hz: 170.7616815149682, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.8340015899014175, natural_frequency_hz: 170.7616815149682, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 1.5911466265180183, natural_frequency_hz: 170.7616815149682, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 128.4176603165836, natural_frequency_hz: 170.7616815149682, damping_ratio: 0.008,
      delay_s: 0.0}
