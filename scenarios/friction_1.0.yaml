name: friction_1.0
description: >-
  High friction: coefficient 1.0 at hands and feet. Wider friction pyramids; the torque
  limits rather than friction bound the polytopes.
contact: {mu: 1.0}
