# yaml-language-server: $schema=scenario.schema.json
# 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle32
description: 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
seed: 5
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 63.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [12.7934, 0.0616, 1.5], goal: [-12.7293, -0.0428, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [12.3985, 2.4606, 1.5], goal: [-12.5061, -2.5749, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [11.673, 4.9723, 1.5], goal: [-11.7327, -4.9256, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [10.5736, 7.1686, 1.5], goal: [-10.5071, -7.0049, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [8.9816, 9.0018, 1.5], goal: [-8.9678, -9.091, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [7.0849, 10.5409, 1.5], goal: [-6.9978, -10.6738, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [4.9083, 11.8372, 1.5], goal: [-4.927, -11.6841, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [2.5584, 12.3914, 1.5], goal: [-2.4425, -12.5875, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a9, start: [0.0007, 12.7197, 1.5], goal: [-0.0593, -12.7674, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a10, start: [-2.4227, 12.451, 1.5], goal: [2.4138, -12.448, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a11, start: [-4.8828, 11.823, 1.5], goal: [4.8196, -11.7992, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a12, start: [-7.0138, 10.588, 1.5], goal: [7.075, -10.6394, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a13, start: [-9.1003, 9.0898, 1.5], goal: [8.9203, -8.9342, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a14, start: [-10.613, 7.1639, 1.5], goal: [10.5665, -6.9865, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a15, start: [-11.752, 4.8205, 1.5], goal: [11.8115, -4.8376, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a16, start: [-12.4509, 2.4767, 1.5], goal: [12.4321, -2.4558, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a17, start: [-12.811, 0.0384, 1.5], goal: [12.7595, -0.0247, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a18, start: [-12.428, -2.5452, 1.5], goal: [12.4658, 2.5436, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a19, start: [-11.7871, -4.8298, 1.5], goal: [11.7857, 4.9607, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a20, start: [-10.4883, -7.029, 1.5], goal: [10.6484, 7.0043, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a21, start: [-8.9606, -8.9336, 1.5], goal: [8.9834, 9.0138, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a22, start: [-7.0778, -10.4949, 1.5], goal: [7.0372, 10.567, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a23, start: [-4.9723, -11.7792, 1.5], goal: [4.8988, 11.8502, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a24, start: [-2.3992, -12.5223, 1.5], goal: [2.5817, 12.4253, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a25, start: [0.0647, -12.8009, 1.5], goal: [-0.019, 12.6471, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a26, start: [2.5556, -12.422, 1.5], goal: [-2.556, 12.4932, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a27, start: [4.8241, -11.7648, 1.5], goal: [-4.8618, 11.6845, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a28, start: [7.1466, -10.6309, 1.5], goal: [-7.0843, 10.4981, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a29, start: [8.9037, -9.0641, 1.5], goal: [-9.0348, 9.0888, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a30, start: [10.6645, -7.0776, 1.5], goal: [-10.5956, 7.1071, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a31, start: [11.835, -4.905, 1.5], goal: [-11.7045, 4.8523, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a32, start: [12.5066, -2.4365, 1.5], goal: [-12.4875, 2.5221, 1.5], shape_size: [1.0, 1.0, 1.0]}
