# The setting of Table III of J-P. Merlet, "Influence of uncertainties on the
# positioning of cable-driven parallel robots", IROS 2019 (HAL hal-02426402), Sec. VII:
# the published planar robot with a 100 kg platform and stiff cables (E = 1e11 Pa,
# certain); rest lengths uncertain by +-0.01 m (the table's first column; set
# length_tolerance: 0.02 for the second).
# Planar robot in the vertical x-z plane (z up), 4 crossing cables.
# NOT CERTIFIED YET: near the corner where the lower cables go slack (a few newtons
# against kilonewtons elsewhere) the branch enclosures hold over boxes of about 10 um
# only; the analysis ends at its 60 s budget with the reason and where the cover of
# the parameter box stopped (docs/benchmarks.md). The step-1 values are the vertex
# candidates (marked as such).
robot:
  name: merlet2019_planar_table3
  planar: true
  gravity: 9.81
  platform: {mass: 100.0}
  cables:
    # anchor = winch exit point A (world frame, [x, z]); attachment = B (platform frame)
    # the upper winches go to the lower corners of the platform (the cables cross)
    - {name: cable_1, anchor: [-1.0, 1.0], attachment: [-0.25, -0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 1.0e11}
    - {name: cable_2, anchor: [1.0, 1.0], attachment: [0.25, -0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 1.0e11}
    - {name: cable_3, anchor: [1.0, -1.0], attachment: [0.25, 0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 1.0e11}
    - {name: cable_4, anchor: [-1.0, -1.0], attachment: [-0.25, 0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 1.0e11}
uncertainty:
  young_modulus: [1.0e11, 1.0e11]
  length_tolerance: 0.01
nominal:
  pose: [0.0, -0.2, 0.0]
  # the published IK: Fz = -2000 N at B of the two upper cables (20 N per kg)
  inverse_kinematics: {resolution: fixed_vertical_force, cables: [cable_1, cable_2], value: -2000.0}
analysis: {alpha: 1.0e-5, certify: true, max_time: 60}
