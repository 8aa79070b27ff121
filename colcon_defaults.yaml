# colcon stops descending at the root package.xml, so name msg_defs/ explicitly:
# a plain `colcon build` / `colcon test` from the repository root builds both
# cdpr_accuracy_msgs and cdpr_accuracy.
build:
  base-paths: [".", "msg_defs"]
test:
  base-paths: [".", "msg_defs"]
