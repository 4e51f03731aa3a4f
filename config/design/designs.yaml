# The co-design study's designs (python -m pos_design.design, make design): dimensions [m, deg],
# figures of the stage model, model files beside this one. pos_simulation.codesign runs them.
designs:
- name: table2
  role: the paper's Table 2
  tr_m: 0.00116
  alpha_deg: 10.36
  lf_m: 0.00256
  tf_m: 0.0005
  tilt_range_mrad: 0.7705059618995017
  first_frequency_hz: 626.3546775574158
  tilt_frequency_hz: 3028.333160483022
  loaded_tilt_frequency_hz: 170.7616815149682
  unloaded_model: table2_unloaded.yaml
  loaded_model: table2_loaded.yaml
- name: optimum
  role: Eq. 23 optimum (PSO)
  tr_m: 0.0005
  alpha_deg: 7.161464169755425
  lf_m: 0.001
  tf_m: 0.0016342029629737322
  tilt_range_mrad: 1.7634685435507937
  first_frequency_hz: 450.00000425637415
  tilt_frequency_hz: 450.00000425637415
  loaded_tilt_frequency_hz: 97.53787420943418
  unloaded_model: optimum_unloaded.yaml
  loaded_model: optimum_loaded.yaml
- name: stiffest
  role: corner of the box with the highest first frequency
  tr_m: 0.002
  alpha_deg: 0.0
  lf_m: 0.001
  tf_m: 0.002
  tilt_range_mrad: 0.37933790247091975
  first_frequency_hz: 1531.8085076846307
  tilt_frequency_hz: 4588.830158418808
  loaded_tilt_frequency_hz: 346.2105869454736
  unloaded_model: stiffest_unloaded.yaml
  loaded_model: stiffest_loaded.yaml
- name: widest
  role: corner of the box with the widest tilt range
  tr_m: 0.0005
  alpha_deg: 0.0
  lf_m: 0.003
  tf_m: 0.0005
  tilt_range_mrad: 0.46871487150570196
  first_frequency_hz: 242.3933205803702
  tilt_frequency_hz: 901.8070348699281
  loaded_tilt_frequency_hz: 60.28825995804957
  unloaded_model: widest_unloaded.yaml
  loaded_model: widest_loaded.yaml
- name: grid_11
  role: "grid: tr at 25 %, \u03B1r at 25 % of their ranges, lf and tf the optimum's"
  tr_m: 0.000875
  alpha_deg: 11.25
  lf_m: 0.001
  tf_m: 0.0016342029629737322
  tilt_range_mrad: 0.9975024384983511
  first_frequency_hz: 689.1706219733649
  tilt_frequency_hz: 2750.624409782542
  loaded_tilt_frequency_hz: 169.00149442395335
  unloaded_model: grid_11_unloaded.yaml
  loaded_model: grid_11_loaded.yaml
- name: grid_12
  role: "grid: tr at 25 %, \u03B1r at 50 % of their ranges, lf and tf the optimum's"
  tr_m: 0.000875
  alpha_deg: 22.5
  lf_m: 0.001
  tf_m: 0.0016342029629737322
  tilt_range_mrad: 0.8281687660457163
  first_frequency_hz: 669.1738515920665
  tilt_frequency_hz: 3953.813123808085
  loaded_tilt_frequency_hz: 183.54160351683524
  unloaded_model: grid_12_unloaded.yaml
  loaded_model: grid_12_loaded.yaml
- name: grid_13
  role: "grid: tr at 25 %, \u03B1r at 75 % of their ranges, lf and tf the optimum's"
  tr_m: 0.000875
  alpha_deg: 33.75
  lf_m: 0.001
  tf_m: 0.0016342029629737322
  tilt_range_mrad: 0.6072101106136356
  first_frequency_hz: 622.6779425616222
  tilt_frequency_hz: 5304.770642584935
  loaded_tilt_frequency_hz: 179.63415636110315
  unloaded_model: grid_13_unloaded.yaml
  loaded_model: grid_13_loaded.yaml
- name: grid_21
  role: "grid: tr at 50 %, \u03B1r at 25 % of their ranges, lf and tf the optimum's"
  tr_m: 0.00125
  alpha_deg: 11.25
  lf_m: 0.001
  tf_m: 0.0016342029629737322
  tilt_range_mrad: 0.6997900431656886
  first_frequency_hz: 922.1114462409872
  tilt_frequency_hz: 3622.9335161614604
  loaded_tilt_frequency_hz: 230.5516304855358
  unloaded_model: grid_21_unloaded.yaml
  loaded_model: grid_21_loaded.yaml
- name: grid_22
  role: "grid: tr at 50 %, \u03B1r at 50 % of their ranges, lf and tf the optimum's"
  tr_m: 0.00125
  alpha_deg: 22.5
  lf_m: 0.001
  tf_m: 0.0016342029629737322
  tilt_range_mrad: 0.6585717940484458
  first_frequency_hz: 867.3236908947113
  tilt_frequency_hz: 4684.079001162731
  loaded_tilt_frequency_hz: 236.75248584880669
  unloaded_model: grid_22_unloaded.yaml
  loaded_model: grid_22_loaded.yaml
- name: grid_23
  role: "grid: tr at 50 %, \u03B1r at 75 % of their ranges, lf and tf the optimum's"
  tr_m: 0.00125
  alpha_deg: 33.75
  lf_m: 0.001
  tf_m: 0.0016342029629737322
  tilt_range_mrad: 0.5316376590287399
  first_frequency_hz: 799.3341377237205
  tilt_frequency_hz: 5901.764014677278
  loaded_tilt_frequency_hz: 228.83106709554875
  unloaded_model: grid_23_unloaded.yaml
  loaded_model: grid_23_loaded.yaml
- name: grid_31
  role: "grid: tr at 75 %, \u03B1r at 25 % of their ranges, lf and tf the optimum's"
  tr_m: 0.0016250000000000001
  alpha_deg: 11.25
  lf_m: 0.001
  tf_m: 0.0016342029629737322
  tilt_range_mrad: 0.5622109722465466
  first_frequency_hz: 1153.8847388000124
  tilt_frequency_hz: 4428.919592913652
  loaded_tilt_frequency_hz: 290.58079716347703
  unloaded_model: grid_31_unloaded.yaml
  loaded_model: grid_31_loaded.yaml
- name: grid_32
  role: "grid: tr at 75 %, \u03B1r at 50 % of their ranges, lf and tf the optimum's"
  tr_m: 0.0016250000000000001
  alpha_deg: 22.5
  lf_m: 0.001
  tf_m: 0.0016342029629737322
  tilt_range_mrad: 0.5486363838847712
  first_frequency_hz: 1075.653580091189
  tilt_frequency_hz: 5387.056879411608
  loaded_tilt_frequency_hz: 291.753117869237
  unloaded_model: grid_32_unloaded.yaml
  loaded_model: grid_32_loaded.yaml
- name: grid_33
  role: "grid: tr at 75 %, \u03B1r at 75 % of their ranges, lf and tf the optimum's"
  tr_m: 0.0016250000000000001
  alpha_deg: 33.75
  lf_m: 0.001
  tf_m: 0.0016342029629737322
  tilt_range_mrad: 0.468130828143498
  first_frequency_hz: 990.4206149789064
  tilt_frequency_hz: 6481.284051456592
  loaded_tilt_frequency_hz: 281.07634102228855
  unloaded_model: grid_33_unloaded.yaml
  loaded_model: grid_33_loaded.yaml
