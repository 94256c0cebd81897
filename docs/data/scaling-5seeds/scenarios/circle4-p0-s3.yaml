# yaml-language-server: $schema=scenario.schema.json
# 4 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle4
description: 4 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 3
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [7.9171, -0.0526, 1.5], goal: [-7.9397, 0.0164, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [-0.0812, 7.9866, 1.5], goal: [-0.0042, -8.0681, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [-7.9531, -0.0773, 1.5], goal: [7.9782, 0.0033, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [-0.0139, -7.9826, 1.5], goal: [0.0476, 8.0913, 1.5], shape_size: [1.0, 1.0, 1.0]}
