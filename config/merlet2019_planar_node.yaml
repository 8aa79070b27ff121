# Parameters of the cdpr_accuracy node for the planar robot of Merlet (2019).
#   ros2 run cdpr_accuracy cdpr_accuracy_node --ros-args \
#     --params-file $(ros2 pkg prefix --share cdpr_accuracy)/config/merlet2019_planar_node.yaml
# Only the values that differ from the node's defaults; every parameter, its default
# and range: docs/ros.md (or `ros2 param describe /cdpr_accuracy <name>`). The
# wildcard /**: applies them under any node name and namespace.
/**:
  ros__parameters:
    # Robot description, uncertainty model, IK redundancy resolution (for target
    # poses of ~/analyze_pose) and analysis defaults. Relative paths are resolved
    # against the package share directory (share/cdpr_accuracy/).
    scenario_file: config/merlet2019_planar.yaml
    alpha: 1.0e-5          # accuracy of the certified bounds (m, rad, N); 0: the scenario's
    max_time: 30.0         # time-out (s) of the whole analysis of one sample; 0: the scenario's
