# CoGiRo (config/cogiro.yaml) with a box of nominal rest lengths instead of one
# nominal state (docs/method.md §9): the commanded lengths range over +-0.1 mm around the
# IK lengths of the cdpyr home pose (minimum tension norm, every tension >= 50 N), the
# real ones differ from them by up to +-0.1 mm, and the moduli lie in the cables'
# range [5.0e10, 6.6e10] Pa. The analysis bounds X_r(l + d, E) - X_n(l) over the
# whole box: the position error (m) and the orientation error log(R_r R_n^T) (rad).
# Stiff cables make the box hard: +-0.3 mm is not certified in 60 s (24 parameters).
robot:
  name: cogiro_length_box
  planar: false
  gravity: 9.81
  platform:
    mass: 91.058
    center_of_mass: [-0.034, -0.013, 0.264]
  cables:
    - {name: cable_1, anchor: [-7.11966, 5.47261, 5.41063], attachment: [0.49605, 0.35613, 0.99961],
       diameter: 0.004, linear_density: 0.01194, young_modulus: 6.6e10}    # a_0 -> b_1
    - {name: cable_2, anchor: [7.50556, 5.07892, 5.41820], attachment: [0.49983, -0.34038, 0.99913],
       diameter: 0.004, linear_density: 0.01194, young_modulus: 6.6e10}    # a_1 -> b_2
    - {name: cable_3, anchor: [7.14351, -5.54158, 5.39749], attachment: [-0.50453, -0.34632, 0.99765],
       diameter: 0.004, linear_density: 0.01194, young_modulus: 6.6e10}    # a_2 -> b_3
    - {name: cable_4, anchor: [-7.47855, -5.15440, 5.40093], attachment: [-0.50968, 0.35080, 0.99759],
       diameter: 0.004, linear_density: 0.01194, young_modulus: 6.6e10}    # a_3 -> b_0
    - {name: cable_5, anchor: [-7.40830, 5.19141, 5.39874], attachment: [-0.50316, -0.26997, 0.0],
       diameter: 0.004, linear_density: 0.01194, young_modulus: 6.6e10}    # a_4 -> b_7
    - {name: cable_6, anchor: [7.22425, 5.36889, 5.40799], attachment: [-0.50316, 0.49282, 0.0],
       diameter: 0.004, linear_density: 0.01194, young_modulus: 6.6e10}    # a_5 -> b_4
    - {name: cable_7, anchor: [7.42883, -5.26133, 5.38777], attachment: [0.50214, 0.27502, -0.00067],
       diameter: 0.004, linear_density: 0.01194, young_modulus: 6.6e10}    # a_6 -> b_5
    - {name: cable_8, anchor: [-7.19673, -5.43978, 5.39277], attachment: [0.50316, -0.49282, 0.0],
       diameter: 0.004, linear_density: 0.01194, young_modulus: 6.6e10}    # a_7 -> b_6
uncertainty:
  young_modulus: [5.0e10, 6.6e10]
  length_tolerance: 1.0e-4
nominal:
  pose: [-0.0231, -0.0231, 1.5816, 0.0, 0.0, 0.0]      # the DK's initial guess
  # the IK lengths (E = 6.6e10 Pa) of that pose +- 0.1 mm
  lengths_box: [[9.692683532, 9.692883532], [9.378426854, 9.378626854],
                [9.728295775, 9.728495775], [9.400512817, 9.400712817],
                [9.713343634, 9.713543634], [10.004016282, 10.004216282],
                [9.740018439, 9.740218439], [10.017993558, 10.018193558]]
analysis: {alpha: 1.0e-5, certify: true, max_time: 60}
