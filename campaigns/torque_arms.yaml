# Torque-controlled arms (controller.compliant_limbs: [lf, rf]) against the default four
# compliant limbs, on the falls of wall_mc.yaml (same seed, sampler and ranges: the same
# 200 samples), for the two adaptive controllers.
# fallctl campaign campaigns/torque_arms.yaml [--samples N] [--out DIR]
# python benchmarks/paired_campaigns.py DIR:adaptive-mpc@default DIR:adaptive-mpc@arms
name: torque_arms
base: wall_fall
controllers: [adaptive-qp, adaptive-mpc]
samples: 200
seed: 1
sampler: sobol
duration_s: 3.0
variants:
  default: {}
  arms: {controller.compliant_limbs: [lf, rf]}
vary:
  push.force_N: {uniform: [150, 450]}
  push.duration_s: {uniform: [0.1, 0.2]}
  push.direction[1]: {uniform: [-0.27, 0.27]}
  wall.angle_deg: {uniform: [0, 20]}
  wall.distance_m: {uniform: [0.8, 1.0]}
  wall.yaw_deg: {uniform: [-10, 10]}
  contact.mu: {normal: [0.7, 0.1], min: 0.3}
  contact.pad_stiffness_N_per_m: {loguniform: [1.5e4, 6.0e4]}
