# Stiff variant of the published planar example (config/merlet2019_planar.yaml):
# the same robot, pose and IK, with cables 1000 times stiffer, E = 5e9 Pa nominal
# and uncertain in [4e9, 5e9] Pa, certified to alpha = 1e-9 (m, rad). Not in the
# paper: the benchmark case of the verification issue. The pose error is then
# about 5e-5 m, and the forces are very sensitive to the geometry.
robot:
  name: merlet2019_planar_stiff
  planar: true
  gravity: 9.81
  platform: {mass: 1.0}
  cables:
    # anchor = winch exit point A (world frame, [x, z]); attachment = B (platform frame)
    # the upper winches go to the lower corners of the platform (the cables cross)
    - {name: cable_1, anchor: [-1.0, 1.0], attachment: [-0.25, -0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e9}
    - {name: cable_2, anchor: [1.0, 1.0], attachment: [0.25, -0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e9}
    - {name: cable_3, anchor: [1.0, -1.0], attachment: [0.25, 0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e9}
    - {name: cable_4, anchor: [-1.0, -1.0], attachment: [-0.25, 0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e9}
uncertainty:
  young_modulus: [4.0e9, 5.0e9]
  length_tolerance: 0.0
nominal:
  pose: [0.0, -0.2, 0.0]
  # the published IK: symmetric solution with Fz = -20 N (per kg of platform) at B
  # of the two upper cables
  inverse_kinematics: {resolution: fixed_vertical_force, cables: [cable_1, cable_2], value: -20.0}
analysis: {alpha: 1.0e-9, certify: true}
