"""The robot description: cable model, robot and uncertainty, parameters, scenarios (docs/method.md §1,
§2, §5; README, "Scenario file").
"""
