# yaml-language-server: $schema=scenario.schema.json
# 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle32
description: 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
seed: 1
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 63.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [12.7348, 0.0901, 1.5], goal: [-12.8036, 0.0897, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [12.4501, 2.4686, 1.5], goal: [-12.4222, -2.5021, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [11.7731, 4.778, 1.5], goal: [-11.7125, -4.8648, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [10.5525, 7.1314, 1.5], goal: [-10.626, -7.083, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [8.93, 8.9838, 1.5], goal: [-9.0625, -9.0507, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [7.1238, 10.5427, 1.5], goal: [-7.0767, -10.4905, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [4.9648, 11.8082, 1.5], goal: [-4.8642, -11.8078, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [2.4161, 12.5817, 1.5], goal: [-2.4808, -12.5646, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a9, start: [0.0247, 12.7877, 1.5], goal: [0.0226, -12.6489, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a10, start: [-2.576, 12.4935, 1.5], goal: [2.4758, -12.5753, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a11, start: [-4.8442, 11.8337, 1.5], goal: [4.8911, -11.8112, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a12, start: [-7.0058, 10.5885, 1.5], goal: [7.0759, -10.536, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a13, start: [-9.0736, 9.0671, 1.5], goal: [9.0398, -8.9457, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a14, start: [-10.6483, 7.1342, 1.5], goal: [10.5249, -7.1574, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a15, start: [-11.6922, 4.9447, 1.5], goal: [11.8385, -4.8781, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a16, start: [-12.5329, 2.3854, 1.5], goal: [12.5169, -2.44, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a17, start: [-12.6653, -0.0436, 1.5], goal: [12.6754, 0.0279, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a18, start: [-12.4267, -2.3912, 1.5], goal: [12.4179, 2.4804, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a19, start: [-11.6843, -4.8879, 1.5], goal: [11.7811, 4.7774, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a20, start: [-10.5519, -6.9899, 1.5], goal: [10.652, 7.1508, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a21, start: [-8.9711, -9.0541, 1.5], goal: [9.0569, 8.9455, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a22, start: [-7.0075, -10.6741, 1.5], goal: [7.1388, 10.5195, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a23, start: [-4.8974, -11.7999, 1.5], goal: [4.9107, 11.6989, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a24, start: [-2.5047, -12.5866, 1.5], goal: [2.4365, 12.472, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a25, start: [-0.0788, -12.7058, 1.5], goal: [-0.0239, 12.7775, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a26, start: [2.5147, -12.5015, 1.5], goal: [-2.4105, 12.5142, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a27, start: [4.9345, -11.7948, 1.5], goal: [-4.8637, 11.7025, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a28, start: [7.173, -10.638, 1.5], goal: [-7.1224, 10.5012, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a29, start: [8.9547, -8.9505, 1.5], goal: [-8.9636, 8.9289, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a30, start: [10.5618, -7.0896, 1.5], goal: [-10.5536, 7.0649, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a31, start: [11.7805, -4.8045, 1.5], goal: [-11.7179, 4.8455, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a32, start: [12.4774, -2.5104, 1.5], goal: [-12.5658, 2.4246, 1.5], shape_size: [1.0, 1.0, 1.0]}
