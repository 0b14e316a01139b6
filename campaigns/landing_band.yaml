# The landing band (wbqp.landing_jump_per_speed, fallctl/maths/wbqp/impact_band.py) on
# the falls of wall_mc.yaml (same seed, sampler and ranges: the same 200 samples), for
# adaptive-mpc only: k0 (one band for every joint, the behaviour before the band), k25
# (2.5, the default) and k30.
# fallctl campaign campaigns/landing_band.yaml [--samples N] [--out DIR] [--jobs 1]
# python benchmarks/paired_campaigns.py DIR:adaptive-mpc@k0 DIR:adaptive-mpc@k25 ...
name: landing_band
base: wall_fall
controllers: [adaptive-mpc]
samples: 200
seed: 1
sampler: sobol
duration_s: 3.0
variants:
  k0: {wbqp.landing_jump_per_speed: 0.0}
  k25: {wbqp.landing_jump_per_speed: 2.5}
  k30: {wbqp.landing_jump_per_speed: 3.0}
vary:
  push.force_N: {uniform: [150, 450]}
  push.duration_s: {uniform: [0.1, 0.2]}
  push.direction[1]: {uniform: [-0.27, 0.27]}
  wall.angle_deg: {uniform: [0, 20]}
  wall.distance_m: {uniform: [0.8, 1.0]}
  wall.yaw_deg: {uniform: [-10, 10]}
  contact.mu: {normal: [0.7, 0.1], min: 0.3}
  contact.pad_stiffness_N_per_m: {loguniform: [1.5e4, 6.0e4]}
