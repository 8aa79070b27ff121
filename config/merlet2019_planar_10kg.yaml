# The published planar example: J-P. Merlet, "Influence of uncertainties on the
# positioning of cable-driven parallel robots", IROS 2019 (HAL hal-02426402), Sec. VII.
# Variant: the same robot, cables and moduli with a 10 kg platform (the upper cables
# hold Fz = -200 N each; the cables sag less and the forces move more per modulus).
# Planar robot in the vertical x-z plane (z up), 4 crossing cables.
# Cable: 6 mm nitrile, mu = 0.2219 kg/m, E = 5e6 Pa (uncertain in [4e6, 5e6] Pa).
# g = 9.81 (9.8 does not reproduce the published digits).
robot:
  name: merlet2019_planar_10kg
  planar: true
  gravity: 9.81
  platform: {mass: 10.0}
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
  young_modulus: [4.0e6, 5.0e6]
  length_tolerance: 0.0
nominal:
  pose: [0.0, -0.2, 0.0]
  # the published IK: symmetric solution with Fz = -20 N per kg of platform at B of the
  # two upper cables
  inverse_kinematics: {resolution: fixed_vertical_force, cables: [cable_1, cable_2], value: -200.0}
analysis: {alpha: 1.0e-5, certify: true}
