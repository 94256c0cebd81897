# yaml-language-server: $schema=scenario.schema.json
# 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle32
description: 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
seed: 2
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 63.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [12.6847, -0.0403, 1.5], goal: [-12.6696, -0.0816, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [12.5078, 2.5297, 1.5], goal: [-12.5502, -2.5729, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [11.7182, 4.904, 1.5], goal: [-11.7507, -4.9425, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [10.5731, 7.1076, 1.5], goal: [-10.602, -7.0471, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [9.0967, 9.0398, 1.5], goal: [-9.0248, -9.0657, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [7.0429, 10.5888, 1.5], goal: [-6.9955, -10.5315, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [4.8361, 11.848, 1.5], goal: [-4.8783, -11.7244, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [2.4054, 12.4087, 1.5], goal: [-2.5436, -12.4109, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a9, start: [0.036, 12.8022, 1.5], goal: [0.0289, -12.7511, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a10, start: [-2.4807, 12.5064, 1.5], goal: [2.5564, -12.5001, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a11, start: [-4.794, 11.7859, 1.5], goal: [4.9383, -11.7636, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a12, start: [-7.0352, 10.5544, 1.5], goal: [7.0783, -10.6434, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a13, start: [-9.083, 8.9109, 1.5], goal: [9.0436, -9.0119, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a14, start: [-10.5071, 7.1408, 1.5], goal: [10.5636, -6.979, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a15, start: [-11.7448, 4.9257, 1.5], goal: [11.7446, -4.9332, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a16, start: [-12.5534, 2.4202, 1.5], goal: [12.5085, -2.5614, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a17, start: [-12.8284, 0.0666, 1.5], goal: [12.6523, -0.0099, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a18, start: [-12.49, -2.4599, 1.5], goal: [12.4885, 2.5714, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a19, start: [-11.7131, -4.8576, 1.5], goal: [11.7867, 4.8738, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a20, start: [-10.4936, -7.1284, 1.5], goal: [10.6244, 7.0848, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a21, start: [-9.0948, -9.0439, 1.5], goal: [9.0886, 9.0601, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a22, start: [-7.1712, -10.6273, 1.5], goal: [6.9757, 10.6521, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a23, start: [-4.9504, -11.8517, 1.5], goal: [4.9689, 11.7524, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a24, start: [-2.5203, -12.5779, 1.5], goal: [2.4619, 12.461, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a25, start: [0.0047, -12.831, 1.5], goal: [-0.0704, 12.6744, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a26, start: [2.4721, -12.5273, 1.5], goal: [-2.4613, 12.4448, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a27, start: [4.9544, -11.6708, 1.5], goal: [-4.9606, 11.705, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a28, start: [7.0863, -10.5325, 1.5], goal: [-7.1609, 10.5236, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a29, start: [8.9945, -8.9694, 1.5], goal: [-8.9225, 9.0766, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a30, start: [10.6454, -7.1632, 1.5], goal: [-10.4913, 7.0967, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a31, start: [11.6804, -4.9215, 1.5], goal: [-11.739, 4.8496, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a32, start: [12.4771, -2.4231, 1.5], goal: [-12.4229, 2.4933, 1.5], shape_size: [1.0, 1.0, 1.0]}
