# yaml-language-server: $schema=scenario.schema.json
# 8 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle8
description: 8 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 4
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [8.0886, 0.0023, 1.5], goal: [-7.9048, -0.0838, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [5.6783, 5.6322, 1.5], goal: [-5.5965, -5.7219, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [0.0743, 8.0088, 1.5], goal: [0.0804, -8.0046, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [-5.6708, 5.7146, 1.5], goal: [5.7537, -5.6829, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [-7.9062, 0.0858, 1.5], goal: [7.9355, 0.0218, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [-5.6159, -5.5683, 1.5], goal: [5.69, 5.5835, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [-0.0004, -8.0013, 1.5], goal: [0.0, 8.0917, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [5.6268, -5.7121, 1.5], goal: [-5.6524, 5.6851, 1.5], shape_size: [1.0, 1.0, 1.0]}
