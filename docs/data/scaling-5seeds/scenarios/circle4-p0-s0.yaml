# yaml-language-server: $schema=scenario.schema.json
# 4 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle4
description: 4 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 0
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [8.0, 0.0, 1.5], goal: [-8.0, 0.0, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [0.0, 8.0, 1.5], goal: [-0.0, -8.0, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [-8.0, 0.0, 1.5], goal: [8.0, -0.0, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [-0.0, -8.0, 1.5], goal: [0.0, 8.0, 1.5], shape_size: [1.0, 1.0, 1.0]}
