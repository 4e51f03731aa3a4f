provenance:
  generator: python -m pos_design.design_data (make design-data)
  geometry_version: 2
  paper_fixed:
    t1_m: 0.003
    lp_m: 0.01798
    br_m: 0.0105
    bf_m: 0.005
    l1_m: 0.001
    l2_m: 0.002
  assumed:
    stack_height_m: 0.01
    output_block_length_m: 0.005
    output_block_height_m: 0.005
    fillet_radius_m: 0.0
  mesh:
    rule: pos_design.geometry.MeshDensity
    densities:
      RA:
      - size_m: 0.0015
        n_thin: 1
        corner_layers: 0
        corner_ratio: 0.3
        layout: 1
      - size_m: 0.001
        n_thin: 2
        corner_layers: 0
        corner_ratio: 0.3
        layout: 1
      - size_m: 0.0007
        n_thin: 3
        corner_layers: 0
        corner_ratio: 0.3
        layout: 1
      FH:
      - size_m: 0.0015
        n_thin: 1
        corner_layers: 1
        corner_ratio: 0.3
        layout: 2
      - size_m: 0.001
        n_thin: 2
        corner_layers: 2
        corner_ratio: 0.3
        layout: 2
      - size_m: 0.0007
        n_thin: 3
        corner_layers: 3
        corner_ratio: 0.3
        layout: 2
    model: quarter (symmetry planes x = 0, y = 0)
    cells: hexahedra, grid lines on every face of the solid
  element:
    name: ElementVector(ElementHex2)
    order: 2
    quadrature: Gauss, intorder = 4 (3 x 3 x 3 points)
  solver: 'scipy.sparse.linalg.splu (SuperLU, MMD_AT_PLUS_A ordering, symmetric mode: diagonal pivots)'
  loading: rigid loading face by master-slave elimination (u = U + Theta x r), unit forces and moments
    at its centre; opposite face clamped
  material:
    E_pa: 200000000000.0
    nu: 0.3
    rho_kg_m3: 7850.0
    source: ANSYS Engineering Data default "Structural Steel" (E = 200 GPa, nu = 0.3, rho = 7850 kg/m^3)
  units: 'SI: m/N, rad/(N m), cross terms m/(N m) = rad/N'
  libraries:
    python: 3.11.7
    scikit-fem: 12.0.2
    numpy: 2.4.6
    scipy: 1.17.1
  machine:
    platform: Linux-6.18.44-fc-v2836-x86_64-with-glibc2.36
    cpus: 2
  generated_utc: '2026-12-18T00:55:49+00:00'
  wall_s: 273.9
studies:
- part: RA
  point:
  - 0.00116
  - 10.36
  levels:
  - point:
    - 0.00116
    - 10.36
    compliance:
    - - 1.5836991e-06
      - 0.0
      - 0.0
      - 0.0
      - 4.630901e-05
      - 0.0
      - 0.0
    - - 0.0
      - 1.2942588e-06
      - 0.0
      - -9.5319579e-05
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.5810388e-07
      - 0.0
      - 0.0
      - 0.0
      - -3.9769201e-08
    - - 0.0
      - -9.5319579e-05
      - 0.0
      - 0.0086327723
      - 0.0
      - 0.0
      - 0.0
    - - 4.630901e-05
      - 0.0
      - 0.0
      - 0.0
      - 0.0042131017
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.00088364578
      - 0.0
    - - 0.0
      - 0.0
      - -3.9769201e-08
      - 0.0
      - 0.0
      - 0.0
      - 1.840629e-08
    n_dofs: 7857
    n_elements: 224
    volume_m3: 1.6250153e-06
    solve_s: 17.74
    size_m: 0.0015
    n_thin: 1
  - point:
    - 0.00116
    - 10.36
    compliance:
    - - 1.6188266e-06
      - 0.0
      - 0.0
      - 0.0
      - 4.7887067e-05
      - 0.0
      - 0.0
    - - 0.0
      - 1.3328813e-06
      - 0.0
      - -9.820103e-05
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.6401081e-07
      - 0.0
      - 0.0
      - 0.0
      - -4.0702779e-08
    - - 0.0
      - -9.820103e-05
      - 0.0
      - 0.0088946712
      - 0.0
      - 0.0
      - 0.0
    - - 4.7887067e-05
      - 0.0
      - 0.0
      - 0.0
      - 0.0043566454
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.00089741123
      - 0.0
    - - 0.0
      - 0.0
      - -4.0702779e-08
      - 0.0
      - 0.0
      - 0.0
      - 1.8571246e-08
    n_dofs: 25623
    n_elements: 828
    volume_m3: 1.6250153e-06
    solve_s: 103.19
    size_m: 0.001
    n_thin: 2
  - point:
    - 0.00116
    - 10.36
    compliance:
    - - 1.6256237e-06
      - 0.0
      - 0.0
      - 0.0
      - 4.8194473e-05
      - 0.0
      - 0.0
    - - 0.0
      - 1.3401868e-06
      - 0.0
      - -9.873842e-05
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.6519822e-07
      - 0.0
      - 0.0
      - 0.0
      - -4.0874753e-08
    - - 0.0
      - -9.873842e-05
      - 0.0
      - 0.008944643
      - 0.0
      - 0.0
      - 0.0
    - - 4.8194473e-05
      - 0.0
      - 0.0
      - 0.0
      - 0.0043851312
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.00090094694
      - 0.0
    - - 0.0
      - 0.0
      - -4.0874753e-08
      - 0.0
      - 0.0
      - 0.0
      - 1.8599769e-08
    n_dofs: 56253
    n_elements: 1936
    volume_m3: 1.6250153e-06
    solve_s: 1178.05
    size_m: 0.0007
    n_thin: 3
  changes:
    C[x,x]:
    - 2.17
    - 0.418
    C[x,theta_y]:
    - 3.295
    - 0.638
    C[y,y]:
    - 2.898
    - 0.545
    C[y,theta_x]:
    - 2.934
    - 0.544
    C[z,z]:
    - 3.602
    - 0.719
    C[z,stack]:
    - 2.294
    - 0.421
    C[theta_x,theta_x]:
    - 2.944
    - 0.559
    C[theta_y,theta_y]:
    - 3.295
    - 0.65
    C[theta_z,theta_z]:
    - 1.534
    - 0.392
    C[stack,stack]:
    - 0.888
    - 0.153
  generated_utc: '2026-12-17T10:09:54+00:00'
- part: FH
  point:
  - 0.00256
  - 0.0005
  generated_utc: '2026-12-18T00:53:29+00:00'
  wall_s: 134.6
  levels:
  - point:
    - 0.00256
    - 0.0005
    compliance:
    - - 1.2599647e-05
      - 0.0
      - 0.0
      - 0.0
      - 0.0018155415
      - 0.0
    - - 0.0
      - 1.7666726e-06
      - 0.0
      - -0.00062771539
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.5394018e-08
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -0.00062771539
      - 0.0
      - 0.26790097
      - 0.0
      - 0.0
    - - 0.0018155415
      - 0.0
      - 0.0
      - 0.0
      - 0.26790097
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.12652615
    n_dofs: 14490
    n_elements: 432
    volume_m3: 1.128e-07
    solve_s: 3.29
    size_m: 0.0015
    n_thin: 1
    corner_layers: 1
    corner_ratio: 0.3
    layout: 2
  - point:
    - 0.00256
    - 0.0005
    compliance:
    - - 1.2640119e-05
      - 0.0
      - 0.0
      - 0.0
      - 0.0018212334
      - 0.0
    - - 0.0
      - 1.7729015e-06
      - 0.0
      - -0.00062965252
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.5420677e-08
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -0.00062965252
      - 0.0
      - 0.26873749
      - 0.0
      - 0.0
    - - 0.0018212334
      - 0.0
      - 0.0
      - 0.0
      - 0.26873749
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.1273375
    n_dofs: 23142
    n_elements: 720
    volume_m3: 1.128e-07
    solve_s: 8.22
    size_m: 0.001
    n_thin: 2
    corner_layers: 2
    corner_ratio: 0.3
    layout: 2
  - point:
    - 0.00256
    - 0.0005
    compliance:
    - - 1.2663552e-05
      - 0.0
      - 0.0
      - 0.0
      - 0.0018245345
      - 0.0
    - - 0.0
      - 1.7766433e-06
      - 0.0
      - -0.00063079456
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.543801e-08
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -0.00063079456
      - 0.0
      - 0.26922468
      - 0.0
      - 0.0
    - - 0.0018245345
      - 0.0
      - 0.0
      - 0.0
      - 0.26922468
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.12810145
    n_dofs: 77022
    n_elements: 2660
    volume_m3: 1.128e-07
    solve_s: 122.89
    size_m: 0.0007
    n_thin: 3
    corner_layers: 3
    corner_ratio: 0.3
    layout: 2
  changes:
    C[x,x]:
    - 0.32
    - 0.185
    C[x,theta_y]:
    - 0.313
    - 0.181
    C[y,y]:
    - 0.351
    - 0.211
    C[y,theta_x]:
    - 0.308
    - 0.181
    C[z,z]:
    - 0.173
    - 0.112
    C[theta_x,theta_x]:
    - 0.311
    - 0.181
    C[theta_y,theta_y]:
    - 0.311
    - 0.181
    C[theta_z,theta_z]:
    - 0.637
    - 0.596
- part: FH
  point:
  - 0.0005
  - 0.0005
  generated_utc: '2026-12-18T00:53:15+00:00'
  wall_s: 119.9
  levels:
  - point:
    - 0.0005
    - 0.0005
    compliance:
    - - 1.1292471e-06
      - 0.0
      - 0.0
      - 0.0
      - 0.00029810668
      - 0.0
    - - 0.0
      - 1.6296299e-07
      - 0.0
      - -0.00010484986
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 6.9995879e-09
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -0.00010484986
      - 0.0
      - 0.080591309
      - 0.0
      - 0.0
    - - 0.00029810668
      - 0.0
      - 0.0
      - 0.0
      - 0.080591309
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0089945398
    n_dofs: 12810
    n_elements: 384
    volume_m3: 1.025e-07
    solve_s: 2.44
    size_m: 0.0015
    n_thin: 1
    corner_layers: 1
    corner_ratio: 0.3
    layout: 2
  - point:
    - 0.0005
    - 0.0005
    compliance:
    - - 1.140287e-06
      - 0.0
      - 0.0
      - 0.0
      - 0.00030102077
      - 0.0
    - - 0.0
      - 1.643965e-07
      - 0.0
      - -0.00010584266
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 7.0259995e-09
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -0.00010584266
      - 0.0
      - 0.081372686
      - 0.0
      - 0.0
    - - 0.00030102077
      - 0.0
      - 0.0
      - 0.0
      - 0.081372686
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.009100985
    n_dofs: 20790
    n_elements: 648
    volume_m3: 1.025e-07
    solve_s: 6.6
    size_m: 0.001
    n_thin: 2
    corner_layers: 2
    corner_ratio: 0.3
    layout: 2
  - point:
    - 0.0005
    - 0.0005
    compliance:
    - - 1.1457425e-06
      - 0.0
      - 0.0
      - 0.0
      - 0.00030246277
      - 0.0
    - - 0.0
      - 1.651452e-07
      - 0.0
      - -0.00010634332
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 7.0428249e-09
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -0.00010634332
      - 0.0
      - 0.081761218
      - 0.0
      - 0.0
    - - 0.00030246277
      - 0.0
      - 0.0
      - 0.0
      - 0.081761218
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0091602739
    n_dofs: 69762
    n_elements: 2410
    volume_m3: 1.025e-07
    solve_s: 110.71
    size_m: 0.0007
    n_thin: 3
    corner_layers: 3
    corner_ratio: 0.3
    layout: 2
  changes:
    C[x,x]:
    - 0.968
    - 0.476
    C[x,theta_y]:
    - 0.968
    - 0.477
    C[y,y]:
    - 0.872
    - 0.453
    C[y,theta_x]:
    - 0.938
    - 0.471
    C[z,z]:
    - 0.376
    - 0.239
    C[theta_x,theta_x]:
    - 0.96
    - 0.475
    C[theta_y,theta_y]:
    - 0.96
    - 0.475
    C[theta_z,theta_z]:
    - 1.17
    - 0.647
- part: FH
  point:
  - 0.003
  - 0.0005
  generated_utc: '2026-12-18T00:55:49+00:00'
  wall_s: 153.9
  levels:
  - point:
    - 0.003
    - 0.0005
    compliance:
    - - 1.7469778e-05
      - 0.0
      - 0.0
      - 0.0
      - 0.0022932121
      - 0.0
    - - 0.0
      - 2.4574876e-06
      - 0.0
      - -0.00079198307
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.7170935e-08
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -0.00079198307
      - 0.0
      - 0.30851952
      - 0.0
      - 0.0
    - - 0.0022932121
      - 0.0
      - 0.0
      - 0.0
      - 0.30851952
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.1695777
    n_dofs: 14490
    n_elements: 432
    volume_m3: 1.15e-07
    solve_s: 7.77
    size_m: 0.0015
    n_thin: 1
    corner_layers: 1
    corner_ratio: 0.3
    layout: 2
  - point:
    - 0.003
    - 0.0005
    compliance:
    - - 1.7520142e-05
      - 0.0
      - 0.0
      - 0.0
      - 0.0022996452
      - 0.0
    - - 0.0
      - 2.4654166e-06
      - 0.0
      - -0.00079417263
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.719834e-08
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -0.00079417263
      - 0.0
      - 0.30938178
      - 0.0
      - 0.0
    - - 0.0022996452
      - 0.0
      - 0.0
      - 0.0
      - 0.30938178
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.17054773
    n_dofs: 23142
    n_elements: 720
    volume_m3: 1.15e-07
    solve_s: 16.86
    size_m: 0.001
    n_thin: 2
    corner_layers: 2
    corner_ratio: 0.3
    layout: 2
  - point:
    - 0.003
    - 0.0005
    compliance:
    - - 1.7549866e-05
      - 0.0
      - 0.0
      - 0.0
      - 0.0023034264
      - 0.0
    - - 0.0
      - 2.4704019e-06
      - 0.0
      - -0.00079548
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.7215918e-08
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -0.00079548
      - 0.0
      - 0.30989064
      - 0.0
      - 0.0
    - - 0.0023034264
      - 0.0
      - 0.0
      - 0.0
      - 0.30989064
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.17158567
    n_dofs: 77022
    n_elements: 2660
    volume_m3: 1.15e-07
    solve_s: 129.05
    size_m: 0.0007
    n_thin: 3
    corner_layers: 3
    corner_ratio: 0.3
    layout: 2
  changes:
    C[x,x]:
    - 0.287
    - 0.169
    C[x,theta_y]:
    - 0.28
    - 0.164
    C[y,y]:
    - 0.322
    - 0.202
    C[y,theta_x]:
    - 0.276
    - 0.164
    C[z,z]:
    - 0.159
    - 0.102
    C[theta_x,theta_x]:
    - 0.279
    - 0.164
    C[theta_y,theta_y]:
    - 0.279
    - 0.164
    C[theta_z,theta_z]:
    - 0.569
    - 0.605
- part: FH
  point:
  - 0.0005
  - 0.003
  generated_utc: '2026-12-18T00:55:21+00:00'
  wall_s: 112.2
  levels:
  - point:
    - 0.0005
    - 0.003
    compliance:
    - - 1.648365e-08
      - 0.0
      - 0.0
      - 0.0
      - 3.5976109e-06
      - 0.0
    - - 0.0
      - 1.0170237e-08
      - 0.0
      - -2.3349284e-06
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.5152284e-09
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -2.3349284e-06
      - 0.0
      - 0.0011865079
      - 0.0
      - 0.0
    - - 3.5976109e-06
      - 0.0
      - 0.0
      - 0.0
      - 0.0011865079
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0012200612
    n_dofs: 3450
    n_elements: 88
    volume_m3: 1.15e-07
    solve_s: 1.01
    size_m: 0.0015
    n_thin: 1
    corner_layers: 1
    corner_ratio: 0.3
    layout: 2
  - point:
    - 0.0005
    - 0.003
    compliance:
    - - 1.6734169e-08
      - 0.0
      - 0.0
      - 0.0
      - 3.6602569e-06
      - 0.0
    - - 0.0
      - 1.0259271e-08
      - 0.0
      - -2.3652773e-06
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.526721e-09
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -2.3652773e-06
      - 0.0
      - 0.0012051068
      - 0.0
      - 0.0
    - - 3.6602569e-06
      - 0.0
      - 0.0
      - 0.0
      - 0.0012051068
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0012309358
    n_dofs: 17010
    n_elements: 528
    volume_m3: 1.15e-07
    solve_s: 12.9
    size_m: 0.001
    n_thin: 2
    corner_layers: 2
    corner_ratio: 0.3
    layout: 2
  - point:
    - 0.0005
    - 0.003
    compliance:
    - - 1.6768628e-08
      - 0.0
      - 0.0
      - 0.0
      - 3.6685129e-06
      - 0.0
    - - 0.0
      - 1.0277104e-08
      - 0.0
      - -2.3702082e-06
      - 0.0
      - 0.0
    - - 0.0
      - 0.0
      - 1.5286246e-09
      - 0.0
      - 0.0
      - 0.0
    - - 0.0
      - -2.3702082e-06
      - 0.0
      - 0.0012077442
      - 0.0
      - 0.0
    - - 3.6685129e-06
      - 0.0
      - 0.0
      - 0.0
      - 0.0012077442
      - 0.0
    - - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0
      - 0.0012328855
    n_dofs: 47982
    n_elements: 1640
    volume_m3: 1.15e-07
    solve_s: 98.16
    size_m: 0.0007
    n_thin: 3
    corner_layers: 3
    corner_ratio: 0.3
    layout: 2
  changes:
    C[x,x]:
    - 1.497
    - 0.205
    C[x,theta_y]:
    - 1.712
    - 0.225
    C[y,y]:
    - 0.868
    - 0.174
    C[y,theta_x]:
    - 1.283
    - 0.208
    C[z,z]:
    - 0.753
    - 0.125
    C[theta_x,theta_x]:
    - 1.543
    - 0.218
    C[theta_y,theta_y]:
    - 1.543
    - 0.218
    C[theta_z,theta_z]:
    - 0.883
    - 0.158
