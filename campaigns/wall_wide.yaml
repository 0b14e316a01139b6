# A wider set of wall falls than wall_mc.yaml, on another seed, never used to tune
# anything: stronger and shorter pushes, more sideways, walls from -5 (overhanging) to 25
# deg, nearer and farther, more yaw, mu uniform 0.35-1.0, softer and stiffer pads;
# adaptive-mpc as configured (default), under eq. 1's fixed servo reference (paper) and
# with the arms torque controlled (arms).
# fallctl campaign campaigns/wall_wide.yaml [--samples N] [--out DIR]
name: wall_wide
base: wall_fall
controllers: [adaptive-mpc]
samples: 100
seed: 7
sampler: sobol
duration_s: 3.0
variants:
  default: {}
  paper: {wbqp.reference_offset_rad: 0.0}
  arms: {controller.compliant_limbs: [lf, rf]}
vary:
  push.force_N: {uniform: [100, 450]}
  push.duration_s: {uniform: [0.08, 0.2]}
  push.direction[1]: {uniform: [-0.36, 0.36]}
  wall.angle_deg: {uniform: [-5, 25]}
  wall.distance_m: {uniform: [0.75, 1.05]}
  wall.yaw_deg: {uniform: [-15, 15]}
  contact.mu: {uniform: [0.35, 1.0]}
  contact.pad_stiffness_N_per_m: {loguniform: [1.0e4, 8.0e4]}
