name: friction_0.3
description: >-
  Slippery contacts: friction coefficient 0.3 at hands and feet (0.7 in the paper). The
  friction pyramids shrink, so the hands cannot hold much tangential force: tests sliding
  of the hands down the wall and of the feet on the floor.
contact: {mu: 0.3}
