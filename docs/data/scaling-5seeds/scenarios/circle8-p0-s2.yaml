# yaml-language-server: $schema=scenario.schema.json
# 8 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle8
description: 8 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 2
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [7.9523, -0.0403, 1.5], goal: [-7.9372, -0.0816, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [5.6769, 5.7026, 1.5], goal: [-5.7193, -5.7458, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [-0.045, 8.0315, 1.5], goal: [0.0125, -8.07, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [-5.6703, 5.6907, 1.5], goal: [5.6414, -5.6302, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [-7.9065, 0.0366, 1.5], goal: [7.9783, -0.0625, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [-5.6877, -5.6546, 1.5], goal: [5.7351, 5.712, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [-0.0364, -7.9152, 1.5], goal: [-0.0058, 8.0388, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [5.5783, -5.7359, 1.5], goal: [-5.7165, 5.7337, 1.5], shape_size: [1.0, 1.0, 1.0]}
