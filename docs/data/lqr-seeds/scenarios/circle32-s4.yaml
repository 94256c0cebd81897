# yaml-language-server: $schema=scenario.schema.json
# 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle32
description: 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
seed: 4
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 63.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [12.821, 0.0023, 1.5], goal: [-12.6371, -0.0838, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [12.5092, 2.4593, 1.5], goal: [-12.4274, -2.5491, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [11.8375, 4.8813, 1.5], goal: [-11.6828, -4.877, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [10.5727, 7.1315, 1.5], goal: [-10.4898, -7.0998, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [9.0969, 9.089, 1.5], goal: [-9.0676, -8.9814, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [7.1147, 10.6752, 1.5], goal: [-7.0406, -10.6599, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [4.8721, 11.7619, 1.5], goal: [-4.8724, -11.6715, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [2.454, 12.4325, 1.5], goal: [-2.4795, -12.4595, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a9, start: [0.0878, 12.7488, 1.5], goal: [-0.0464, -12.6464, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a10, start: [-2.4856, 12.5229, 1.5], goal: [2.4792, -12.5444, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a11, start: [-4.834, 11.8173, 1.5], goal: [4.8106, -11.7712, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a12, start: [-7.1014, 10.5207, 1.5], goal: [7.018, -10.4941, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a13, start: [-8.9263, 8.9796, 1.5], goal: [9.0511, -9.0948, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a14, start: [-10.5036, 7.0812, 1.5], goal: [10.6507, -7.1186, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a15, start: [-11.788, 4.8421, 1.5], goal: [11.8577, -4.8866, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a16, start: [-12.4878, 2.5752, 1.5], goal: [12.5684, -2.505, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a17, start: [-12.7709, 0.0614, 1.5], goal: [12.6539, -0.0216, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a18, start: [-12.4125, -2.4004, 1.5], goal: [12.4344, 2.3997, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a19, start: [-11.7057, -4.8481, 1.5], goal: [11.7107, 4.8737, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a20, start: [-10.6723, -7.0337, 1.5], goal: [10.5919, 7.1147, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a21, start: [-9.0855, -8.9742, 1.5], goal: [8.9772, 9.003, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a22, start: [-7.1066, -10.5598, 1.5], goal: [7.0874, 10.61, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a23, start: [-4.9598, -11.8182, 1.5], goal: [4.7869, 11.7399, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a24, start: [-2.4878, -12.5653, 1.5], goal: [2.5175, 12.4852, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a25, start: [0.0001, -12.7129, 1.5], goal: [0.087, 12.7502, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a26, start: [2.4027, -12.5585, 1.5], goal: [-2.4452, 12.4523, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a27, start: [4.9235, -11.7611, 1.5], goal: [-4.8965, 11.8111, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a28, start: [7.0103, -10.6296, 1.5], goal: [-7.1154, 10.5697, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a29, start: [9.0846, -8.9407, 1.5], goal: [-8.9388, 9.0294, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a30, start: [10.4882, -7.1165, 1.5], goal: [-10.5862, 7.1534, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a31, start: [11.736, -4.8624, 1.5], goal: [-11.6935, 4.8408, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a32, start: [12.5374, -2.465, 1.5], goal: [-12.4827, 2.5099, 1.5], shape_size: [1.0, 1.0, 1.0]}
