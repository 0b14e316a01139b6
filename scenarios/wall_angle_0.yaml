name: wall_angle_0
description: >-
  A vertical wall (0 deg instead of 10 deg). At hand height the wall is nearer (0.90 m
  instead of ~1.07 m), so the hands land earlier, and its normal is horizontal: the hands
  get no vertical support from the normal force, gravity must be carried by the feet and
  by friction at the hands.
wall: {angle_deg: 0.0}
