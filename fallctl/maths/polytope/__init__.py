"""Torque-limited friction polytopes (eq. 5-13): force map, zonotope, pyramid, vertices."""
