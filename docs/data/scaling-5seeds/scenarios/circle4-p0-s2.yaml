# yaml-language-server: $schema=scenario.schema.json
# 4 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle4
description: 4 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 2
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [7.9523, -0.0403, 1.5], goal: [-7.9372, -0.0816, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [0.02, 8.0457, 1.5], goal: [-0.0624, -8.089, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [-8.045, 0.0315, 1.5], goal: [8.0125, -0.07, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [-0.0135, -7.9661, 1.5], goal: [-0.0154, 8.0266, 1.5], shape_size: [1.0, 1.0, 1.0]}
