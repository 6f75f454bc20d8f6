"""Rotation core: quaternions, conversions, interpolation, gimbal kinematics, virtual balls.

Pure code: no I/O, no clock, no logging. See the module docstrings for the conventions.
"""
