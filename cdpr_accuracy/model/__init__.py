"""The robot description: cable model, robot, uncertainty, parameters, scenarios.

See docs/method.md §1, §2, §5 and the README, "Scenario file".
"""
