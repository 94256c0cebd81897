# yaml-language-server: $schema=scenario.schema.json
# 8 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle8
description: 8 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 3
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [7.9171, -0.0526, 1.5], goal: [-7.9397, 0.0164, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [5.5757, 5.6435, 1.5], goal: [-5.661, -5.7249, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [0.0469, 7.9227, 1.5], goal: [-0.0218, -7.9967, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [-5.6707, 5.6742, 1.5], goal: [5.7044, -5.5656, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [-8.0432, 0.0297, 1.5], goal: [8.0392, -0.0415, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [-5.7566, -5.5622, 1.5], goal: [5.6165, 5.6197, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [0.0783, -7.983, 1.5], goal: [-0.0057, 8.0547, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [5.5629, -5.6155, 1.5], goal: [-5.682, 5.575, 1.5], shape_size: [1.0, 1.0, 1.0]}
