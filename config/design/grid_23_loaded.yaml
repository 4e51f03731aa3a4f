model:
  source: {design: 'tr_m=0.00125, alpha_deg=33.75, lf_m=0.001, tf_m=0.0016342', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '228.83 Hz, 12.8
      % of the static tilt', dominant_tilt_mode: '1077.5 Hz, 87.2 % of the static tilt', design_name: grid_23}
  stage: {antenna_mounted: true}
  paths:
    xx: {dc_gain_urad_per_v: 88.60627650479, natural_frequency_hz: 228.83106709554875, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.2654338319543734, natural_frequency_hz: 228.83106709554875, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 1.0978675176089683, natural_frequency_hz: 228.83106709554875, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 88.60627650479, natural_frequency_hz: 228.83106709554875, damping_ratio: 0.008,
      delay_s: 0.0}
