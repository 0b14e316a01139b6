name: side_wall
description: >-
  A fall sideways onto a wall on the robot's left: wall 0.70 m away at yaw 90 deg
  (inclined 10 deg), the left arm raised sideways (pose pre_impact_left), a 300 N push on
  the right side of the torso toward +y. The left hand lands while the push is still on.
  One hand, asymmetric: tests a single-arm impact, the lateral joints (hip and ankle roll)
  and strikes of the trunk on the wall.
initial_pose: pre_impact_left
wall: {yaw_deg: 90.0, distance_m: 0.70}
push: {direction: [0.0, 1.0, 0.0], point_m: [0.0, -0.132, 0.25]}
