# The hold bands on the G1 (README, "Fall campaigns"): the 200 falls of g1_wall_mc.yaml,
# adaptive-mpc with the standard mode's stiff servo bounded over its interval for a
# velocity band (default: 0.1 rad/s, 0.3 in REST) and without (no_bands).
# fallctl campaign campaigns/g1_hold_bands.yaml [--samples N] [--out DIR]
name: g1_hold_bands
base: wall_fall
robot: g1
controllers: [adaptive-mpc]
variants:
  default: {}
  no_bands: {wbqp.hold_velocity_band: 0.0, controller.rest_velocity_band: 0.0}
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
