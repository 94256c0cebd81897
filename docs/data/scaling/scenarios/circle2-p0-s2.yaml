# yaml-language-server: $schema=scenario.schema.json
# 2 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle2
description: 2 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 2
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [7.9523, -0.0403, 1.5], goal: [-7.9372, -0.0816, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [-7.98, 0.0457, 1.5], goal: [7.9376, -0.089, 1.5], shape_size: [1.0, 1.0, 1.0]}
