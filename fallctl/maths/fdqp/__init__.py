"""The force-distribution QP (eq. 14-30)."""
