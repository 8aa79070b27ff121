# CoGiRo (config/cogiro.yaml) for certified maps over cells of poses
# (`cdpr-accuracy workspace --cells`, docs/method.md §13). A cell needs an IK whose
# resolution fixes values: the vertical forces at B of cable_1 and cable_5 are fixed
# to their values in the minimum-tension-norm IK of the cdpyr home pose (-92.8 N,
# -135.1 N), which leaves the other six cables' tensions to the statics. The moduli
# lie in [5.0e10, 6.6e10] Pa and the rest lengths within +-0.1 mm.
# Stiff cables make the box of rest lengths of a cell hard: cells of +-0.1 mm are
# certified in about 4 s each, cells of +-0.5 mm are not in 30 s. Example (8 cells of
# 0.2 mm around the home pose, all certified in about 16 s on 2 cores):
#   cdpr-accuracy workspace config/cogiro_cells.yaml --cells --output /tmp/cogiro_cells \
#     --grid x=-0.0232:-0.0230:2,y=-0.0232:-0.0230:2,z=1.5815:1.5817:2
robot:
  name: cogiro_cells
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
  pose: [-0.0231, -0.0231, 1.5816, 0.0, 0.0, 0.0]
  inverse_kinematics: {resolution: fixed_vertical_force, cables: [cable_1, cable_5],
                       values: [-92.8, -135.1]}
analysis: {alpha: 1.0e-5, certify: true, max_time: 60}
