# The reach task (wbqp.w_reach > 0: a limb off its surface is brought onto it in TRACK,
# fallctl's extension, on by default at 3) against the task off, on the falls of
# wall_mc.yaml (same seed, sampler and ranges: the same 200 samples), adaptive-mpc.
# campaigns/g1_reach.yaml is the same on the G1's falls.
# fallctl campaign campaigns/reach.yaml [--samples N] [--out DIR]
# python benchmarks/paired_campaigns.py DIR:adaptive-mpc@no_reach DIR:adaptive-mpc@default
name: reach
base: wall_fall
controllers: [adaptive-mpc]
samples: 200
seed: 1
sampler: sobol
duration_s: 3.0
variants:
  default: {}
  no_reach: {wbqp.w_reach: 0.0}
vary:
  push.force_N: {uniform: [150, 450]}
  push.duration_s: {uniform: [0.1, 0.2]}
  push.direction[1]: {uniform: [-0.27, 0.27]}
  wall.angle_deg: {uniform: [0, 20]}
  wall.distance_m: {uniform: [0.8, 1.0]}
  wall.yaw_deg: {uniform: [-10, 10]}
  contact.mu: {normal: [0.7, 0.1], min: 0.3}
  contact.pad_stiffness_N_per_m: {loguniform: [1.5e4, 6.0e4]}
