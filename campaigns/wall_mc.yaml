# Randomised wall falls (issue 12): push strength, duration and direction, wall angle,
# distance and yaw, friction and palm pad stiffness; every controller on every sample.
# fallctl campaign campaigns/wall_mc.yaml [--samples N] [--out DIR] [--address HOST:PORT]
name: wall_mc
base: wall_fall
controllers: [pd, low-pd, adaptive-qp, adaptive-mpc]
samples: 200
seed: 1
sampler: sobol
duration_s: 3.0
vary:
  push.force_N: {uniform: [150, 450]}
  push.duration_s: {uniform: [0.1, 0.2]}
  push.direction[1]: {uniform: [-0.27, 0.27]}
  wall.angle_deg: {uniform: [0, 20]}
  wall.distance_m: {uniform: [0.8, 1.0]}
  wall.yaw_deg: {uniform: [-10, 10]}
  contact.mu: {normal: [0.7, 0.1], min: 0.3}
  contact.pad_stiffness_N_per_m: {loguniform: [1.5e4, 6.0e4]}
