"""Statics and kinematics: the residual H, batched Newton, DK and IK."""
