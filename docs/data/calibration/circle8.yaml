# yaml-language-server: $schema=scenario.schema.json
# 8 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle8
description: 8 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 0
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [8.0, 0.0, 1.5], goal: [-8.0, 0.0, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [5.6569, 5.6569, 1.5], goal: [-5.6569, -5.6569, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [0.0, 8.0, 1.5], goal: [-0.0, -8.0, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [-5.6569, 5.6569, 1.5], goal: [5.6569, -5.6569, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [-8.0, 0.0, 1.5], goal: [8.0, -0.0, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [-5.6569, -5.6569, 1.5], goal: [5.6569, 5.6569, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [-0.0, -8.0, 1.5], goal: [0.0, 8.0, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [5.6569, -5.6569, 1.5], goal: [-5.6569, 5.6569, 1.5], shape_size: [1.0, 1.0, 1.0]}
