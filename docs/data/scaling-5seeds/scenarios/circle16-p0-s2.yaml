# yaml-language-server: $schema=scenario.schema.json
# 16 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle16
description: 16 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 2
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [7.9523, -0.0403, 1.5], goal: [-7.9372, -0.0816, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [7.4111, 3.1072, 1.5], goal: [-7.4535, -3.1504, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [5.6118, 5.6883, 1.5], goal: [-5.6444, -5.7268, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [3.048, 7.4249, 1.5], goal: [-3.0769, -7.3644, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [0.0935, 8.0366, 1.5], goal: [-0.0217, -8.0625, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [-3.0923, 7.3932, 1.5], goal: [3.1397, -7.3359, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [-5.6932, 5.7417, 1.5], goal: [5.651, -5.6181, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [-7.4696, 2.9824, 1.5], goal: [7.3314, -2.9846, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a9, start: [-7.964, 0.0698, 1.5], goal: [8.0289, -0.0187, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a10, start: [-7.3877, -3.0428, 1.5], goal: [7.4635, 3.0491, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a11, start: [-5.5784, -5.6341, 1.5], goal: [5.7227, 5.6565, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a12, start: [-3.023, -7.4232, 1.5], goal: [3.066, 7.3343, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a13, start: [-0.0799, -8.0923, 1.5], goal: [0.0404, 7.9913, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a14, start: [3.141, -7.324, 1.5], goal: [-3.0844, 7.4858, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a15, start: [5.6753, -5.6037, 1.5], goal: [-5.6754, 5.5961, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a16, start: [7.3254, -3.1252, 1.5], goal: [-7.3703, 2.984, 1.5], shape_size: [1.0, 1.0, 1.0]}
