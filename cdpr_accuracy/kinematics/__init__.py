"""Statics and kinematics: the residual H, batched Newton, DK and IK (docs/method.md §3, §4)."""
