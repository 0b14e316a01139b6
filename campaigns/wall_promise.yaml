# The method's promise across falls, on a seed never used to choose anything: the ranges
# of wall_mc.yaml with the friction uniform over 0.4-1.0 (wall_mc.yaml's normal puts 95 %
# of its falls within 0.5-0.9): push 150-450 N for 0.10-0.20 s, direction within +-15 deg
# of the wall's normal, wall 0-20 deg, 0.80-1.00 m away, yawed +-10 deg, palm pad stiffness
# x0.5-2 of its nominal 3e4 N/m; every controller on every sample.
# fallctl campaign campaigns/wall_promise.yaml [--samples N] [--out DIR] [--address HOST:PORT]
name: wall_promise
base: wall_fall
controllers: [pd, low-pd, adaptive-qp, adaptive-mpc]
samples: 200
seed: 14
sampler: sobol
duration_s: 3.0
vary:
  push.force_N: {uniform: [150, 450]}
  push.duration_s: {uniform: [0.1, 0.2]}
  push.direction[1]: {uniform: [-0.27, 0.27]}
  wall.angle_deg: {uniform: [0, 20]}
  wall.distance_m: {uniform: [0.8, 1.0]}
  wall.yaw_deg: {uniform: [-10, 10]}
  contact.mu: {uniform: [0.4, 1.0]}
  contact.pad_stiffness_N_per_m: {loguniform: [1.5e4, 6.0e4]}
