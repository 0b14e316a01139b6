name: ground_fall
description: >-
  A forward fall onto the floor, no wall: the 300 N push tips the robot forward and the
  hands (arms forward and down, pose pre_impact_ground) land on the ground. Tests the
  method with hand contacts on the floor, far below the CoM, and knee or trunk strikes.
initial_pose: pre_impact_ground
wall: {enabled: false}
