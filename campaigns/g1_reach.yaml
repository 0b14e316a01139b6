# The reach task on the G1 (README, "Fall campaigns"): the 200 falls of g1_wall_mc.yaml,
# adaptive-mpc with the task (the default, wbqp.w_reach 3), without it (no_reach) and on
# the feet only (feet).
# fallctl campaign campaigns/g1_reach.yaml [--samples N] [--out DIR]
# python benchmarks/paired_campaigns.py DIR:adaptive-mpc@no_reach DIR:adaptive-mpc@default
name: g1_reach
base: wall_fall
robot: g1
controllers: [adaptive-mpc]
variants:
  default: {}
  no_reach: {wbqp.w_reach: 0.0}
  feet: {controller.reach_limbs: [lf, rf]}
samples: 200
seed: 1
sampler: sobol
duration_s: 3.0
vary:
  push.force_N: {uniform: [128, 384]}
  push.duration_s: {uniform: [0.1, 0.2]}
  push.direction[1]: {uniform: [-0.27, 0.27]}
  wall.angle_deg: {uniform: [0, 20]}
  wall.distance_m: {uniform: [0.667, 0.833]}
  wall.yaw_deg: {uniform: [-10, 10]}
  contact.mu: {normal: [0.7, 0.1], min: 0.3}
  contact.pad_stiffness_N_per_m: {loguniform: [1.5e4, 6.0e4]}
