# Parameters of the cdpr_accuracy node for the planar robot of Merlet (2019).
#   ros2 run cdpr_accuracy cdpr_accuracy_node --ros-args \
#     --params-file $(ros2 pkg prefix --share cdpr_accuracy)/config/merlet2019_planar_node.yaml
cdpr_accuracy:
  ros__parameters:
    # Relative paths are resolved against the package share directory
    # (share/cdpr_accuracy/), so this is <share>/config/merlet2019_planar.yaml.
    scenario_file: config/merlet2019_planar.yaml
    alpha: 1.0e-5      # accuracy of the certified bounds (m, rad)
    certify: true      # run step 2 (certification) after the fast estimate
