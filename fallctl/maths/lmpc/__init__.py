"""One linear MPC per limb and their recombination into a CoM plan (eq. 31-37)."""
