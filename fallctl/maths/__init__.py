"""The paper's stages as pure functions and programs (numpy, scipy, cdd, pydrake.solvers).

Never imports ``pydrake.systems``, ``pydrake.multibody`` or ``pydrake.geometry``: every stage
is testable without a plant or a Simulator.
"""
