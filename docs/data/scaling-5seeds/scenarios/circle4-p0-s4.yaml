# yaml-language-server: $schema=scenario.schema.json
# 4 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle4
description: 4 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 4
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [8.0886, 0.0023, 1.5], goal: [-7.9048, -0.0838, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [0.0215, 7.9753, 1.5], goal: [0.0604, -8.0651, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [-7.9257, 0.0088, 1.5], goal: [8.0804, -0.0046, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [-0.0139, -7.9422, 1.5], goal: [0.0968, 7.9739, 1.5], shape_size: [1.0, 1.0, 1.0]}
