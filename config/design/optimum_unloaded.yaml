model:
  source: {design: 'tr_m=0.0005, alpha_deg=7.16146, lf_m=0.001, tf_m=0.0016342', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '450 Hz, 20.3
      % of the static tilt', dominant_tilt_mode: '1520.1 Hz, 79.5 % of the static tilt', design_name: optimum}
  stage: {antenna_mounted: false}
  paths:
    xx: {dc_gain_urad_per_v: 293.9114239251323, natural_frequency_hz: 450.00000425637415, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 4.197506927318409, natural_frequency_hz: 450.00000425637415, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 3.641681132647059, natural_frequency_hz: 450.00000425637415, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 293.9114239251323, natural_frequency_hz: 450.00000425637415, damping_ratio: 0.008,
      delay_s: 0.0}
