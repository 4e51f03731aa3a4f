model:
  source: {design: 'tr_m=0.000875, alpha_deg=33.75, lf_m=0.001, tf_m=0.0016342', generator: python
      -m pos_design.design (make design), damping_ratio: 0.008 (assumed), tilt_mode: '179.63 Hz, 11.5
      % of the static tilt', dominant_tilt_mode: '961.13 Hz, 88.4 % of the static tilt', design_name: grid_13}
  stage: {antenna_mounted: true}
  paths:
    xx: {dc_gain_urad_per_v: 101.20168510227259, natural_frequency_hz: 179.63415636110315, damping_ratio: 0.008,
      delay_s: 0.0}
    xy: {dc_gain_urad_per_v: 1.4453156280896824, natural_frequency_hz: 179.63415636110315, damping_ratio: 0.008,
      delay_s: 0.0}
    yx: {dc_gain_urad_per_v: 1.25392971224866, natural_frequency_hz: 179.63415636110315, damping_ratio: 0.008,
      delay_s: 0.0}
    yy: {dc_gain_urad_per_v: 101.20168510227259, natural_frequency_hz: 179.63415636110315, damping_ratio: 0.008,
      delay_s: 0.0}
