model:
  source: {design: 'tr_m=0.00125, alpha_deg=11.25, lf_m=0.001, tf_m=0.0016342', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '3622.9 Hz, 94.6
      % of the static tilt', dominant_tilt_mode: '3622.9 Hz, 94.6 % of the static tilt', design_name: grid_21}
  stage: {antenna_mounted: false}
  paths:
    xx: {dc_gain_urad_per_v: 116.63167386094811, natural_frequency_hz: 3622.9335161614604, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.665679586176197, natural_frequency_hz: 3622.9335161614604, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 1.445113498809261, natural_frequency_hz: 3622.9335161614604, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 116.63167386094811, natural_frequency_hz: 3622.9335161614604, damping_ratio: 0.008,
      delay_s: 0.0}
