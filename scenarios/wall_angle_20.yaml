name: wall_angle_20
description: >-
  A wall inclined 20 deg (top leaning away). At hand height the wall is farther (~1.26 m
  instead of ~1.07 m): the hands meet it later in the fall, with more momentum, and its
  normal points more upward, so the hands can carry more of the weight. Tests the reach
  of the arms and the split of gravity between hands and feet.
wall: {angle_deg: 20.0}
