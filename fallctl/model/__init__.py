"""Model facts: the robot description's types, the HRP-4-class data, its URDF writer.

Imports nothing of fallctl but :mod:`fallctl.errors`.
"""
