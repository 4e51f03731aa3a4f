model:
  source: {design: 'tr_m=0.00125, alpha_deg=11.25, lf_m=0.001, tf_m=0.0016342', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '230.55 Hz, 19.5
      % of the static tilt', dominant_tilt_mode: '757.38 Hz, 61.0 % of the static tilt', design_name: grid_21}
  stage: {antenna_mounted: true}
  paths:
    xx: {dc_gain_urad_per_v: 116.63167386094811, natural_frequency_hz: 230.5516304855358, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.665679586176197, natural_frequency_hz: 230.5516304855358, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 1.445113498809261, natural_frequency_hz: 230.5516304855358, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 116.63167386094811, natural_frequency_hz: 230.5516304855358, damping_ratio: 0.008,
      delay_s: 0.0}
