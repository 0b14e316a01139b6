# Unitree G1, 29 dof (no hands), from the PyPI package example-robot-data (not copied here).
# Units: m, deg where a key says so, N m, kg m^2.
name: g1
description: Unitree G1 29-dof humanoid (rev 1.0 URDF of example-robot-data, 33.3 kg)
urdf: package://example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf
floating_base: pelvis
torso: torso_link
# The URDF's collisions are STL meshes (Drake builds no convex hull from STL) and 4 small
# sole spheres; every collision element is dropped and replaced by the primitives below:
# sole corner spheres and fist pads (the polytopes need the patch corners) and coarse
# strike shapes sized from the STL meshes' bounding boxes (measured from the files).
urdf_collisions: strip
# The strike shapes only approximate the links and overlap at the joints.
self_collisions: false
shapes_visual_rgba: [0.9, 0.5, 0.15, 0.25]  # faint primitives: the mesh visuals show the links
limbs:
  lf:
    joints: [left_hip_pitch_joint, left_hip_roll_joint, left_hip_yaw_joint, left_knee_joint,
             left_ankle_pitch_joint, left_ankle_roll_joint]
    end_effector: left_ankle_roll_link
    surface: ground
    contact:
      # Sole plane 35 mm below the ankle-roll axis (the URDF's sole spheres: centres at
      # z = -0.030, r 5 mm; the foot mesh spans x -0.066..0.142, y +-0.038).
      frame_xyz_m: [0.038, 0.0, -0.035]
      patch_m: [0.19, 0.06]
      add: corner_spheres
      sphere_radius_m: 0.005
  rf:
    joints: [right_hip_pitch_joint, right_hip_roll_joint, right_hip_yaw_joint, right_knee_joint,
             right_ankle_pitch_joint, right_ankle_roll_joint]
    end_effector: right_ankle_roll_link
    surface: ground
    contact:
      frame_xyz_m: [0.038, 0.0, -0.035]
      patch_m: [0.19, 0.06]
      add: corner_spheres
      sphere_radius_m: 0.005
  lh:
    joints: [left_shoulder_pitch_joint, left_shoulder_roll_joint, left_shoulder_yaw_joint,
             left_elbow_joint, left_wrist_roll_joint, left_wrist_pitch_joint,
             left_wrist_yaw_joint]
    end_effector: left_rubber_hand
    surface: wall
    contact:
      # A fist pad on the end of the rubber hand (its mesh spans x 0..0.132, y -0.048..0.019,
      # z -0.043..0.063 in the hand frame): the frame's z is the hand's -x, the direction in
      # which the wall pushes a fist that hits it. Rubber-pad stiffness, like the HRP-4 palms,
      # shared by a sphere at each corner of the pad (a box's one contact point jumped
      # between its corners at rest).
      frame_xyz_m: [0.132, -0.015, 0.01]
      frame_rpy_deg: [0.0, -90.0, 0.0]
      patch_m: [0.06, 0.05]
      stiffness: pad
      add: pad_corners
  rh:
    joints: [right_shoulder_pitch_joint, right_shoulder_roll_joint, right_shoulder_yaw_joint,
             right_elbow_joint, right_wrist_roll_joint, right_wrist_pitch_joint,
             right_wrist_yaw_joint]
    end_effector: right_rubber_hand
    surface: wall
    contact:
      frame_xyz_m: [0.132, 0.015, 0.01]
      frame_rpy_deg: [0.0, -90.0, 0.0]
      patch_m: [0.06, 0.05]
      stiffness: pad
      add: pad_corners
joint_groups:
  trunk: [waist_yaw_joint, waist_roll_joint, waist_pitch_joint]
shapes:
  - {name: pelvis_box, body: pelvis, kind: box, size_m: [0.10, 0.13, 0.14],
     xyz_m: [0.0, 0.0, -0.07], strike_group: trunk}
  - {name: torso_box, body: torso_link, kind: box, size_m: [0.15, 0.21, 0.30],
     xyz_m: [0.008, 0.0, 0.155], strike_group: trunk}
  - {name: head_sphere, body: head_link, kind: sphere, size_m: [0.075],
     xyz_m: [0.004, 0.0, 0.43], strike_group: head}
  - {name: left_thigh, body: left_hip_roll_link, kind: capsule, size_m: [0.05, 0.16],
     xyz_m: [-0.027, 0.0, -0.15], rpy_deg: [0.0, 10.0, 0.0], strike_group: leg}
  - {name: right_thigh, body: right_hip_roll_link, kind: capsule, size_m: [0.05, 0.16],
     xyz_m: [-0.027, 0.0, -0.15], rpy_deg: [0.0, 10.0, 0.0], strike_group: leg}
  - {name: left_shank, body: left_knee_link, kind: capsule, size_m: [0.04, 0.20],
     xyz_m: [0.01, 0.0, -0.14], strike_group: leg}
  - {name: right_shank, body: right_knee_link, kind: capsule, size_m: [0.04, 0.20],
     xyz_m: [0.01, 0.0, -0.14], strike_group: leg}
  - {name: left_upper_arm, body: left_shoulder_roll_link, kind: capsule, size_m: [0.035, 0.10],
     xyz_m: [0.008, 0.003, -0.095], strike_group: arm}
  - {name: right_upper_arm, body: right_shoulder_roll_link, kind: capsule,
     size_m: [0.035, 0.10], xyz_m: [0.008, -0.003, -0.095], strike_group: arm}
  - {name: left_forearm, body: left_elbow_link, kind: capsule, size_m: [0.03, 0.08],
     xyz_m: [0.04, 0.0, -0.005], rpy_deg: [0.0, 90.0, 0.0], strike_group: arm}
  - {name: right_forearm, body: right_elbow_link, kind: capsule, size_m: [0.03, 0.08],
     xyz_m: [0.04, 0.0, -0.005], rpy_deg: [0.0, 90.0, 0.0], strike_group: arm}
rotor_inertia:
  # The URDF has no rotor inertia. Reflected inertias (armature) of the G1's actuators as
  # used by mjlab (asset_zoo/robots/unitree_g1/g1_constants.py: Unitree's rotor inertias
  # through the two planetary stages): 7520-14 0.01017752, 7520-22 0.025101925,
  # 5020 0.003609725, 4010 0.00425 kg m^2; ankles and waist roll/pitch are driven by two
  # 5020 through a linkage, taken as 2 x 5020 at the nominal 1:1 ratio as mjlab does.
  source: mjlab g1_constants.py (MuJoCo Menagerie unitree_g1 actuators, Unitree motor data)
  values_kgm2:
    left_hip_pitch_joint: 0.01017752
    left_hip_roll_joint: 0.025101925
    left_hip_yaw_joint: 0.01017752
    left_knee_joint: 0.025101925
    left_ankle_pitch_joint: 0.00721945
    left_ankle_roll_joint: 0.00721945
    right_hip_pitch_joint: 0.01017752
    right_hip_roll_joint: 0.025101925
    right_hip_yaw_joint: 0.01017752
    right_knee_joint: 0.025101925
    right_ankle_pitch_joint: 0.00721945
    right_ankle_roll_joint: 0.00721945
    waist_yaw_joint: 0.01017752
    waist_roll_joint: 0.00721945
    waist_pitch_joint: 0.00721945
    left_shoulder_pitch_joint: 0.003609725
    left_shoulder_roll_joint: 0.003609725
    left_shoulder_yaw_joint: 0.003609725
    left_elbow_joint: 0.003609725
    left_wrist_roll_joint: 0.003609725
    left_wrist_pitch_joint: 0.00425
    left_wrist_yaw_joint: 0.00425
    right_shoulder_pitch_joint: 0.003609725
    right_shoulder_roll_joint: 0.003609725
    right_shoulder_yaw_joint: 0.003609725
    right_elbow_joint: 0.003609725
    right_wrist_roll_joint: 0.003609725
    right_wrist_pitch_joint: 0.00425
    right_wrist_yaw_joint: 0.00425
strike_groups: {}
poses:
  half_sitting:
    # mjlab's knees-bent stand, the ankle pitch set so that each sole is flat
    # (hip + knee + ankle pitch = 0: the URDF's hip-roll and knee origins tilt by -/+ 10 deg).
    unit: deg
    joints:
      left_hip_pitch_joint: -17.9
      left_knee_joint: 38.3
      left_ankle_pitch_joint: -20.4
      right_hip_pitch_joint: -17.9
      right_knee_joint: 38.3
      right_ankle_pitch_joint: -20.4
      left_shoulder_pitch_joint: 11.5
      right_shoulder_pitch_joint: 11.5
      left_shoulder_roll_joint: 11.5
      right_shoulder_roll_joint: -11.5
      left_elbow_joint: 34.4
      right_elbow_joint: 34.4
  pre_impact:
    # Arms raised toward the wall, elbows bent, fists leading.
    base: half_sitting
    unit: deg
    joints:
      left_shoulder_pitch_joint: -60.0
      right_shoulder_pitch_joint: -60.0
      left_shoulder_roll_joint: 20.0
      right_shoulder_roll_joint: -20.0
      left_elbow_joint: 45.0
      right_elbow_joint: 45.0
  pre_impact_ground:
    base: half_sitting
    unit: deg
    joints:
      left_shoulder_pitch_joint: -40.0
      right_shoulder_pitch_joint: -40.0
      left_elbow_joint: 20.0
      right_elbow_joint: 20.0
  pre_impact_left:
    base: half_sitting
    unit: deg
    joints:
      left_shoulder_roll_joint: 75.0
      left_elbow_joint: 30.0
figure_joints: [right_hip_pitch_joint, right_knee_joint, right_ankle_pitch_joint,
                right_shoulder_pitch_joint, right_elbow_joint, right_wrist_pitch_joint]
sketch_chains:
  # The head link's frame sits at the waist; the head-top lidar frame marks the head.
  trunk: [pelvis, torso_link, mid360_link]
  leg: [pelvis, "{side}_hip_roll_link", "{side}_knee_link", "{side}_ankle_roll_link", "{c}f_contact"]
  arm: ["{side}_shoulder_pitch_link", "{side}_shoulder_roll_link", "{side}_elbow_link", "{side}_rubber_hand", "{c}h_contact"]
scene:
  wall_distance_m: 0.75
  push_point_m: [-0.067, 0.0, 0.2]
