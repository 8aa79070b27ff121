# Parameters of the cdpr_accuracy node for CoGiRo (8 cables, 6 dof; config/cogiro.yaml).
#   ros2 run cdpr_accuracy cdpr_accuracy_node --ros-args \
#     --params-file $(ros2 pkg prefix --share cdpr_accuracy)/config/cogiro_node.yaml
cdpr_accuracy:
  ros__parameters:
    # Robot description, uncertainty model, IK redundancy resolution (for target
    # poses of ~/analyze_pose) and analysis defaults. Relative paths are resolved
    # against the package share directory (share/cdpr_accuracy/).
    scenario_file: config/cogiro.yaml
    alpha: 1.0e-5          # accuracy of the certified bounds (m, rad, N); 0: the scenario's
    # a sample's estimate takes about 1 s and its certified result 30-40 s on 2 cores
    certify: true          # run step 2 (certification) after the fast estimate
    max_time: 120.0        # time-out (s) of step 1 and of one certification, each
    max_boxes: 0           # box budget of one certification; 0: the scenario's
    publish_estimate: true # publish the step-1 estimate (status ESTIMATE) first
    queue_policy: latest   # 'latest': a new sample replaces the waiting one; 'fifo'
    queue_size: 1          # waiting samples kept with 'fifo'
    input_queue_depth: 100 # cable_lengths subscription depth (read at start)
    frame_id: world        # frame of headers and markers
    diagnostics_period: 1.0
    marker_points: 30
    workspace_workers: 1   # processes for the cells of ~/analyze_workspace (1: in the node)
    workspace_max_cells: 10000  # largest grid ~/analyze_workspace accepts
