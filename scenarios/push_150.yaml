name: push_150
description: >-
  A weak push: 150 N for 0.15 s (half the paper's). The hands reach the wall slower, so the
  momentum to absorb is small; tests that a controller does not overreact (stiffness,
  torques) to a gentle impact.
push: {force_N: 150.0}
