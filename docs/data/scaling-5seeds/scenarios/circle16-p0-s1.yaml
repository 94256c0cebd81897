# yaml-language-server: $schema=scenario.schema.json
# 16 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle16
description: 16 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 1
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [8.0024, 0.0901, 1.5], goal: [-8.0712, 0.0897, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [7.3534, 3.0461, 1.5], goal: [-7.3255, -3.0796, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [5.6668, 5.5624, 1.5], goal: [-5.6062, -5.6492, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [3.0274, 7.4487, 1.5], goal: [-3.1008, -7.4003, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [-0.0732, 7.9806, 1.5], goal: [-0.0593, -8.0475, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [-3.0114, 7.3471, 1.5], goal: [3.0585, -7.2949, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [-5.5645, 5.7018, 1.5], goal: [5.6651, -5.7015, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [-7.4589, 3.1555, 1.5], goal: [7.3942, -3.1383, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a9, start: [-7.9753, 0.0553, 1.5], goal: [8.0226, 0.0835, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a10, start: [-7.4831, -3.0557, 1.5], goal: [7.3829, 2.9739, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a11, start: [-5.6286, -5.5863, 1.5], goal: [5.6754, 5.6089, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a12, start: [-2.9935, -7.3891, 1.5], goal: [3.0636, 7.4416, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a13, start: [-0.0704, -7.9361, 1.5], goal: [0.0367, 8.0574, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a14, start: [2.9998, -7.3306, 1.5], goal: [-3.1232, 7.3073, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a15, start: [5.7279, -5.5846, 1.5], goal: [-5.5815, 5.6512, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a16, start: [7.3458, -3.16, 1.5], goal: [-7.3619, 3.1054, 1.5], shape_size: [1.0, 1.0, 1.0]}
