# yaml-language-server: $schema=scenario.schema.json
# 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle32
description: 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
seed: 3
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 63.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [12.6495, -0.0526, 1.5], goal: [-12.6721, 0.0164, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [12.4066, 2.4706, 1.5], goal: [-12.4919, -2.552, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [11.8101, 4.7952, 1.5], goal: [-11.785, -4.8691, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [10.5727, 7.0911, 1.5], goal: [-10.539, -6.9825, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [8.96, 9.0329, 1.5], goal: [-8.9639, -9.0446, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [6.974, 10.6813, 1.5], goal: [-7.1141, -10.6238, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [4.9508, 11.7802, 1.5], goal: [-4.8782, -11.7085, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [2.39, 12.5291, 1.5], goal: [-2.5091, -12.5696, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a9, start: [0.0321, 12.8187, 1.5], goal: [-0.0586, -12.7064, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a10, start: [-2.5243, 12.5361, 1.5], goal: [2.5284, -12.544, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a11, start: [-4.8065, 11.7947, 1.5], goal: [4.909, -11.6992, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a12, start: [-7.088, 10.6383, 1.5], goal: [7.1494, -10.6661, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a13, start: [-8.9332, 8.9819, 1.5], goal: [8.9991, -9.0739, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a14, start: [-10.5469, 7.0321, 1.5], goal: [10.6608, -7.1187, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a15, start: [-11.7508, 4.8524, 1.5], goal: [11.7858, -4.9331, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a16, start: [-12.5517, 2.5333, 1.5], goal: [12.5382, -2.4706, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a17, start: [-12.6482, -0.0588, 1.5], goal: [12.8026, -0.0662, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a18, start: [-12.3949, -2.4592, 1.5], goal: [12.5091, 2.5781, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a19, start: [-11.7058, -4.8145, 1.5], goal: [11.674, 4.8463, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a20, start: [-10.6696, -7.135, 1.5], goal: [10.5294, 7.1455, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a21, start: [-9.0778, -9.0438, 1.5], goal: [9.0017, 9.0731, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a22, start: [-6.9807, -10.545, 1.5], goal: [7.0165, 10.5956, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a23, start: [-4.8313, -11.8528, 1.5], goal: [4.9085, 11.7369, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a24, start: [-2.466, -12.4538, 1.5], goal: [2.5178, 12.4924, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a25, start: [0.0109, -12.7928, 1.5], goal: [-0.001, 12.6575, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a26, start: [2.4801, -12.4805, 1.5], goal: [-2.4291, 12.4665, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a27, start: [4.7764, -11.7576, 1.5], goal: [-4.9314, 11.8115, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a28, start: [7.0515, -10.6105, 1.5], goal: [-6.9918, 10.5652, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a29, start: [8.9729, -9.0336, 1.5], goal: [-9.007, 8.9218, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a30, start: [10.5959, -6.9895, 1.5], goal: [-10.574, 7.1225, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a31, start: [11.8526, -4.8041, 1.5], goal: [-11.7144, 4.9351, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a32, start: [12.5518, -2.5332, 1.5], goal: [-12.4914, 2.4525, 1.5], shape_size: [1.0, 1.0, 1.0]}
