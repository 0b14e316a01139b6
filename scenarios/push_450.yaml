name: push_450
description: >-
  A strong push: 450 N for 0.15 s (1.5 times the paper's). More momentum at impact: tests
  the torque limits of the arms, the peak hand forces and whether the trunk or the head
  reaches the wall.
push: {force_N: 450.0}
