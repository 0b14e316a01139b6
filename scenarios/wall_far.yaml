name: wall_far
description: >-
  The wall 1.00 m away instead of 0.90 m. The robot falls longer before the hands touch:
  more momentum, the body leaning further, the arms closer to full reach; tests the
  arms' torque limits and strikes of the trunk or the head.
wall: {distance_m: 1.00}
