# Moving servo references (the default) against eq. 1's fixed reference (paper) on the
# G1: the first 40 falls of g1_wall_mc.yaml (same seed, sampler and ranges), adaptive-mpc.
# fallctl campaign campaigns/g1_offsets.yaml [--samples N] [--out DIR]
# python benchmarks/paired_campaigns.py DIR:adaptive-mpc@paper DIR:adaptive-mpc@offset
# rest_band: the REST servo band throughout (controller.rest_band_s: null), the G1's
# better choice (README, "Where this departs from the paper").
name: g1_offsets
base: wall_fall
robot: g1
controllers: [adaptive-mpc]
samples: 40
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
variants:
  paper: {wbqp.reference_offset_rad: 0.0}
  offset: {}
  rest_band: {controller.rest_band_s: null}
