# The published planar robot (config/merlet2019_planar.yaml; Merlet, IROS 2019) with a
# box of nominal rest lengths instead of one nominal state (docs/method.md §9): the
# commanded lengths range over +-1 mm around the published IK lengths (a short motion
# segment), the real ones differ from them by up to +-0.1 mm, and the moduli lie in
# [4.95e6, 5e6] Pa. The analysis bounds X_r(l + d, E) - X_n(l) over the whole box.
robot:
  name: merlet2019_planar_length_box
  planar: true
  gravity: 9.81
  platform: {mass: 1.0}
  cables:
    - {name: cable_1, anchor: [-1.0, 1.0], attachment: [-0.25, -0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e6}
    - {name: cable_2, anchor: [1.0, 1.0], attachment: [0.25, -0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e6}
    - {name: cable_3, anchor: [1.0, -1.0], attachment: [0.25, 0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e6}
    - {name: cable_4, anchor: [-1.0, -1.0], attachment: [-0.25, 0.25],
       diameter: 0.006, linear_density: 0.2219, young_modulus: 5.0e6}
uncertainty:
  young_modulus: [4.95e6, 5.0e6]
  length_tolerance: 1.0e-4
nominal:
  # the published IK lengths (E = 5e6, Fz = -20 N on cables 1, 2) +- 1 mm
  lengths_box: [[1.392880437, 1.394880437], [1.392880437, 1.394880437],
                [1.151156067, 1.153156067], [1.151156067, 1.153156067]]
analysis: {alpha: 1.0e-5, certify: true}
