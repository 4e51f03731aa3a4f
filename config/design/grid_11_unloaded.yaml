model:
  source: {design: 'tr_m=0.000875, alpha_deg=11.25, lf_m=0.001, tf_m=0.0016342', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '2750.6 Hz, 91.4
      % of the static tilt', dominant_tilt_mode: '2750.6 Hz, 91.4 % of the static tilt', design_name: grid_11}
  stage: {antenna_mounted: false}
  paths:
    xx: {dc_gain_urad_per_v: 166.25040641639183, natural_frequency_hz: 2750.624409782542, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 2.3743113598063643, natural_frequency_hz: 2750.624409782542, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 2.059909615815751, natural_frequency_hz: 2750.624409782542, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 166.25040641639183, natural_frequency_hz: 2750.624409782542, damping_ratio: 0.008,
      delay_s: 0.0}
