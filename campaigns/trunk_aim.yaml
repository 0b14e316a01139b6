# PRE's trunk aim (controller.aim_time_s, 0.38 s by default, with the wall clip) against
# no aim, on the samples of wall_mc.yaml (adaptive-mpc); with robot: g1 and the G1's
# scene, or the distribution of wall_wide.yaml, the same variants give the README's
# other rows ("Fall campaigns").
# fallctl campaign campaigns/trunk_aim.yaml [--samples N] [--out DIR] [--address HOST:PORT]
name: trunk_aim
base: wall_fall
controllers: [adaptive-mpc]
samples: 200
seed: 1
sampler: sobol
duration_s: 3.0
variants:
  default: {}
  no_aim: {controller.aim_time_s: 0.0}
vary:
  push.force_N: {uniform: [150, 450]}
  push.duration_s: {uniform: [0.1, 0.2]}
  push.direction[1]: {uniform: [-0.27, 0.27]}
  wall.angle_deg: {uniform: [0, 20]}
  wall.distance_m: {uniform: [0.8, 1.0]}
  wall.yaw_deg: {uniform: [-10, 10]}
  contact.mu: {normal: [0.7, 0.1], min: 0.3}
  contact.pad_stiffness_N_per_m: {loguniform: [1.5e4, 6.0e4]}
