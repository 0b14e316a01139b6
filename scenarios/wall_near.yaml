name: wall_near
description: >-
  The wall 0.80 m away instead of 0.90 m. The hands land earlier in the fall, at a lower
  speed, with the body more upright: less momentum to absorb and a shorter lever arm.
wall: {distance_m: 0.80}
