# yaml-language-server: $schema=scenario.schema.json
# 16 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle16
description: 16 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 3
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [7.9171, -0.0526, 1.5], goal: [-7.9397, 0.0164, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [7.3099, 3.0481, 1.5], goal: [-7.3952, -3.1295, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [5.7038, 5.5796, 1.5], goal: [-5.6786, -5.6535, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [3.0476, 7.4084, 1.5], goal: [-3.0139, -7.2998, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [-0.0432, 8.0297, 1.5], goal: [0.0392, -8.0415, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [-3.1612, 7.4857, 1.5], goal: [3.0211, -7.4282, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [-5.5785, 5.6739, 1.5], goal: [5.6511, -5.6022, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [-7.485, 3.1029, 1.5], goal: [7.3659, -3.1433, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a9, start: [-7.9679, 0.0863, 1.5], goal: [7.9414, 0.026, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a10, start: [-7.4314, -3.0131, 1.5], goal: [7.4355, 3.0052, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a11, start: [-5.5909, -5.6253, 1.5], goal: [5.6934, 5.7209, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a12, start: [-3.0758, -7.3393, 1.5], goal: [3.1372, 7.3115, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a13, start: [0.07, -8.0212, 1.5], goal: [-0.0041, 7.9293, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a14, start: [3.1012, -7.4326, 1.5], goal: [-2.9872, 7.3461, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a15, start: [5.6692, -5.6769, 1.5], goal: [-5.6343, 5.5962, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a16, start: [7.3271, -3.0121, 1.5], goal: [-7.3406, 3.0749, 1.5], shape_size: [1.0, 1.0, 1.0]}
