# The published planar example (config/merlet2019_planar.yaml) with uncertain geometry:
# the published length case (E = 5e6 Pa, rest lengths +-0.01 m) with every winch exit
# point A and platform attachment B known to +-1 mm per coordinate and the platform's
# mass (with payload) to +-10 %: 21 parameters (L0, A, B, mass), certified in about 1 s.
# The published planar example: J-P. Merlet, "Influence of uncertainties on the
# positioning of cable-driven parallel robots", IROS 2019 (HAL hal-02426402), Sec. VII.
# Planar robot in the vertical x-z plane (z up), 4 crossing cables, 1 kg platform.
# Cable: 6 mm nitrile, mu = 0.2219 kg/m, E = 5e6 Pa.
# g = 9.81 (9.8 does not reproduce the published digits).
robot:
  name: merlet2019_planar
  planar: true
  gravity: 9.81
  platform: {mass: 1.0}
  cables:
    # anchor = winch exit point A (world frame, [x, z]); attachment = B (platform frame)
    # the upper winches go to the lower corners of the platform (the cables cross)
    - {name: cable_1, anchor: [-1.0, 1.0], attachment: [-0.25, -0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e6}
    - {name: cable_2, anchor: [1.0, 1.0], attachment: [0.25, -0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e6}
    - {name: cable_3, anchor: [1.0, -1.0], attachment: [0.25, 0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e6}
    - {name: cable_4, anchor: [-1.0, -1.0], attachment: [-0.25, 0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e6}
uncertainty:
  young_modulus: [5.0e6, 5.0e6]
  length_tolerance: 0.01
  # +- m on every coordinate [x, z] of every A (world frame) and of every B (platform
  # frame); per cable lists [[tx, tz], ...] are allowed too
  anchor_tolerance: 0.001
  attachment_tolerance: 0.001
  mass: [0.9, 1.1]
nominal:
  pose: [0.0, -0.2, 0.0]
  # the published IK: symmetric solution with Fz = -20 N (per kg of platform) at B
  # of the two upper cables
  inverse_kinematics: {resolution: fixed_vertical_force, cables: [cable_1, cable_2], value: -20.0}
analysis: {alpha: 1.0e-5, certify: true}
