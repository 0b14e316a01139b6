# The paper's simulation (section VI), every value at its default.
name: wall_fall
description: >-
  The paper's wall fall (section VI): a 300 N push on the back for 0.15 s sends the robot
  onto a wall 0.90 m ahead, inclined 10 deg; hands hit the wall, feet stay on the ground.
  The reference case every other scenario varies one parameter of.
