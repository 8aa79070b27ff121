"""The robot description: cable model, robot and uncertainty, parameters, scenarios."""
