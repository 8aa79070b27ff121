# CoGiRo (config/cogiro.yaml) with an uncertain load: its moduli, the platform's mass
# +-5 % and an external force, certified.
# CoGiRo: the 8-cable suspended CDPR of LIRMM and Tecnalia (Montpellier), frame about
# 15 m x 11 m x 6 m. Spatial robot, world frame z up (REP-103), SI units.
#
# Geometry, platform mass, centre of mass and home pose: the CoGiRo sample robot of
# cdpyr (Philipp Tempel's Python CDPR library), as given in the task brief of
# tracker issue 5 (numbers copied verbatim, m and kg):
#   frame anchors a_0..a_7 (world frame), platform attachments b_0..b_7 (platform
#   frame of cdpyr), cable k goes from frame anchor k to platform attachment
#   pair(k): 0->1, 1->2, 2->3, 3->0, 4->7, 5->4, 6->5, 7->6 (the upper platform
#   points b_0..b_3 go to the frame anchors 3, 0, 1, 2 and the lower ones b_4..b_7 to
#   5, 6, 7, 4: the cables cross, as on the real robot).
#
# Centre of mass. cdpyr gives the attachments in a platform frame whose origin is NOT
# the centre of mass: the centre of mass is at (-0.034, -0.013, 0.264) m in that frame.
# This library's platform frame has its origin at the centre of mass C (gravity acts
# at C, the pose is C's position; model/robot.py). The attachments below are the
# cdpyr values, unchanged, and robot.platform.center_of_mass gives the offset: the
# loader (model/scenario.py) subtracts it, so the model's attachments are b_k - c,
# relative to C, with the axes of the cdpyr platform frame.
#
# Cables: Dyneema SK78 (HMPE) braided rope, 4 mm nominal diameter (the rope size
# reported for CoGiRo; not checked against a CoGiRo document here).
#   diameter 0.004 m; area A0 = pi d^2 / 4 = 1.2566e-5 m^2 (nominal area).
#   linear_density 0.01194 kg/m = specific gravity 0.95 of Dyneema x A0 (a full
#     cross section: an upper estimate, a braid has voids). Source of 0.95:
#     Upffront, "Introduction to Dyneema Rope in Modern Sail Ropes" (2024),
#     https://upffront.com/blog/sailing-equipment-1/introduction-to-dyneema-rope-in-modern-sail-ropes-239
#   young_modulus (of the rope on its nominal area): the DSM Dyneema fibre fact sheet
#     gives a tensile modulus of 109-132 GPa for SK75/SK78 fibre ("Dyneema Fact
#     Sheets", DSM Dyneema, issued 15-11-2010, ref. CIS YA100,
#     http://issuu.com/eurofibers/docs/name8f0d44). A braided rope is less stiff
#     than its fibre (fill factor and braid angle); we take the rope modulus on the
#     nominal area as 0.5 x the fibre modulus, an ASSUMED textbook-order construction
#     factor, not a datasheet value: upper bound 0.5 x 132 GPa = 6.6e10 Pa (new rope),
#     lower bound 0.5 x 109 GPa = 5.45e10 Pa, lowered by about 8 % for wear and
#     creep to 5.0e10 Pa. Uncertainty model: E in [5.0e10, 6.6e10] Pa for every cable.
#
# Nominal pose: the cdpyr home pose (0.0109, -0.0101, 1.3176) m of the cdpyr platform
# frame origin with the identity orientation, i.e. the centre of mass at
# (0.0109 - 0.034, -0.0101 - 0.013, 1.3176 + 0.264) = (-0.0231, -0.0231, 1.5816) m.
# IK: 8 cables for 6 dof (2 redundant): minimum 2-norm of the platform-end tensions
# with every tension >= 50 N (at this pose the optimum has all cables between
# about 280 N and 325 N, so the bound is inactive and every cable is taut).
robot:
  name: cogiro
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
  length_tolerance: 0.0
  # the load: the platform's mass +-5 % (kg) and a force at its centre C (N, world
  # frame [x, y, z]); the nominal state has the platform's mass and the force's midpoint
  mass: [86.5051, 95.6109]
  external_force: [[-10.0, 10.0], [-10.0, 10.0], [-10.0, 0.0]]
nominal:
  pose: [-0.0231, -0.0231, 1.5816, 0.0, 0.0, 0.0]
  inverse_kinematics: {resolution: min_tension_norm, min_tension: 50.0}
analysis: {alpha: 1.0e-5, certify: true}
