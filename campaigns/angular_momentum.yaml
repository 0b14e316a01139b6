# Angular momentum on and off (issue 15): the paper's method (Newton only, eq. 22-37) against
# fallctl's Euler extension (planner.angular_momentum: FDQP moments about the CoM, the plan's
# L, the WBQP's L task), paired on the same randomised wall falls. Wider than wall_mc.yaml in
# the wall's yaw and the push's lateral direction (the falls that turn about the vertical).
# Each variant is a column adaptive-mpc@<variant> of the results and the paired tables.
# fallctl campaign campaigns/angular_momentum.yaml [--samples N] [--out DIR] [--address HOST:PORT]
name: angular_momentum
base: wall_fall
controllers: [adaptive-mpc]
variants:
  paper: {planner.angular_momentum: false}
  L: {planner.angular_momentum: true}
samples: 120
seed: 15
sampler: sobol
duration_s: 3.0
vary:
  push.force_N: {uniform: [150, 450]}
  push.duration_s: {uniform: [0.1, 0.2]}
  push.direction[1]: {uniform: [-0.36, 0.36]}
  wall.angle_deg: {uniform: [0, 20]}
  wall.distance_m: {uniform: [0.8, 1.0]}
  wall.yaw_deg: {uniform: [-20, 20]}
  contact.mu: {normal: [0.7, 0.1], min: 0.3}
  contact.pad_stiffness_N_per_m: {loguniform: [1.5e4, 6.0e4]}
