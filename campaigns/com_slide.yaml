# The CoM task's slide weight (controller.com_slide_factor, 5 by default: eq. 1's CoM task
# weighed 5 times more along the wall's horizontal line in TRACK and REST) against the
# paper's task, alike in every direction (paper_com), on the samples of wall_mc.yaml
# (adaptive-mpc); with robot: g1 and the G1's scene, or the distribution of wall_wide.yaml,
# the same variants give the README's other rows ("Fall campaigns").
# fallctl campaign campaigns/com_slide.yaml [--samples N] [--out DIR] [--address HOST:PORT]
name: com_slide
base: wall_fall
controllers: [adaptive-mpc]
samples: 200
seed: 1
sampler: sobol
duration_s: 3.0
variants:
  default: {}
  paper_com: {controller.com_slide_factor: 1.0}
vary:
  push.force_N: {uniform: [150, 450]}
  push.duration_s: {uniform: [0.1, 0.2]}
  push.direction[1]: {uniform: [-0.27, 0.27]}
  wall.angle_deg: {uniform: [0, 20]}
  wall.distance_m: {uniform: [0.8, 1.0]}
  wall.yaw_deg: {uniform: [-10, 10]}
  contact.mu: {normal: [0.7, 0.1], min: 0.3}
  contact.pad_stiffness_N_per_m: {loguniform: [1.5e4, 6.0e4]}
