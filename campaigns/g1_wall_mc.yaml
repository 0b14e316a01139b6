# Randomised wall falls on the Unitree G1: the distribution of wall_mc.yaml mapped to the
# G1's size. The push is scaled by the mass ratio (33.34 / 39.05 kg: the same velocity
# change per newton second), the wall distance by the robots' nominal scenes (0.75 / 0.90 m:
# models/g1.robot.yaml against the HRP-4-class); the other ranges are wall_mc.yaml's.
# fallctl campaign campaigns/g1_wall_mc.yaml [--samples N] [--out DIR] [--address HOST:PORT]
name: g1_wall_mc
base: wall_fall
robot: g1
controllers: [pd, low-pd, adaptive-qp, adaptive-mpc]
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
