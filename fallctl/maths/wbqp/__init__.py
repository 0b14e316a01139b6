"""The gain-adaptive whole-body QP (eq. 1)."""
