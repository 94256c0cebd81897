# yaml-language-server: $schema=scenario.schema.json
# 8 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle8
description: 8 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 1
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [8.0024, 0.0901, 1.5], goal: [-8.0712, 0.0897, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [5.6192, 5.6415, 1.5], goal: [-5.5913, -5.675, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [0.0099, 7.9055, 1.5], goal: [0.0507, -7.9924, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [-5.6909, 5.7145, 1.5], goal: [5.6175, -5.6662, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [-8.0732, -0.0194, 1.5], goal: [7.9407, -0.0475, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [-5.6068, -5.7008, 1.5], goal: [5.6539, 5.753, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [0.0923, -7.955, 1.5], goal: [0.0082, 7.9554, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [5.589, -5.5629, 1.5], goal: [-5.6536, 5.58, 1.5], shape_size: [1.0, 1.0, 1.0]}
