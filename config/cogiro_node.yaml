# Parameters of the cdpr_accuracy node for CoGiRo (8 cables, 6 dof; config/cogiro.yaml).
#   ros2 run cdpr_accuracy cdpr_accuracy_node --ros-args \
#     --params-file $(ros2 pkg prefix --share cdpr_accuracy)/config/cogiro_node.yaml
# Only the values that differ from the node's defaults; every parameter, its default
# and range: docs/ros.md (or `ros2 param describe /cdpr_accuracy <name>`). The
# wildcard /**: applies them under any node name and namespace.
/**:
  ros__parameters:
    # Robot description, uncertainty model, IK redundancy resolution (for target
    # poses of ~/analyze_pose) and analysis defaults. Relative paths are resolved
    # against the package share directory (share/cdpr_accuracy/).
    scenario_file: config/cogiro.yaml
    alpha: 1.0e-5          # accuracy of the certified bounds (m, rad, N); 0: the scenario's
    # a sample's estimate takes about 0.5 s and its certified result about 1.2 s on 2
    # cores (bench/bench_node.py --robot cogiro; docs/benchmarks.md)
    max_time: 120.0        # time-out (s) of the whole analysis of one sample
