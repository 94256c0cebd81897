# yaml-language-server: $schema=scenario.schema.json
# 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle32
description: 32 robots swap to the antipodal points of a circle of radius 12.73 m (the RVO2 / MADER benchmark).
seed: 0
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 63.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [12.7324, 0.0, 1.5], goal: [-12.7324, 0.0, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [12.4877, 2.484, 1.5], goal: [-12.4877, -2.484, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [11.7632, 4.8725, 1.5], goal: [-11.7632, -4.8725, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [10.5866, 7.0737, 1.5], goal: [-10.5866, -7.0737, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [9.0032, 9.0032, 1.5], goal: [-9.0032, -9.0032, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [7.0737, 10.5866, 1.5], goal: [-7.0737, -10.5866, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [4.8725, 11.7632, 1.5], goal: [-4.8725, -11.7632, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [2.484, 12.4877, 1.5], goal: [-2.484, -12.4877, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a9, start: [0.0, 12.7324, 1.5], goal: [-0.0, -12.7324, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a10, start: [-2.484, 12.4877, 1.5], goal: [2.484, -12.4877, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a11, start: [-4.8725, 11.7632, 1.5], goal: [4.8725, -11.7632, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a12, start: [-7.0737, 10.5866, 1.5], goal: [7.0737, -10.5866, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a13, start: [-9.0032, 9.0032, 1.5], goal: [9.0032, -9.0032, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a14, start: [-10.5866, 7.0737, 1.5], goal: [10.5866, -7.0737, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a15, start: [-11.7632, 4.8725, 1.5], goal: [11.7632, -4.8725, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a16, start: [-12.4877, 2.484, 1.5], goal: [12.4877, -2.484, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a17, start: [-12.7324, 0.0, 1.5], goal: [12.7324, -0.0, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a18, start: [-12.4877, -2.484, 1.5], goal: [12.4877, 2.484, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a19, start: [-11.7632, -4.8725, 1.5], goal: [11.7632, 4.8725, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a20, start: [-10.5866, -7.0737, 1.5], goal: [10.5866, 7.0737, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a21, start: [-9.0032, -9.0032, 1.5], goal: [9.0032, 9.0032, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a22, start: [-7.0737, -10.5866, 1.5], goal: [7.0737, 10.5866, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a23, start: [-4.8725, -11.7632, 1.5], goal: [4.8725, 11.7632, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a24, start: [-2.484, -12.4877, 1.5], goal: [2.484, 12.4877, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a25, start: [-0.0, -12.7324, 1.5], goal: [0.0, 12.7324, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a26, start: [2.484, -12.4877, 1.5], goal: [-2.484, 12.4877, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a27, start: [4.8725, -11.7632, 1.5], goal: [-4.8725, 11.7632, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a28, start: [7.0737, -10.5866, 1.5], goal: [-7.0737, 10.5866, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a29, start: [9.0032, -9.0032, 1.5], goal: [-9.0032, 9.0032, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a30, start: [10.5866, -7.0737, 1.5], goal: [-10.5866, 7.0737, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a31, start: [11.7632, -4.8725, 1.5], goal: [-11.7632, 4.8725, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a32, start: [12.4877, -2.484, 1.5], goal: [-12.4877, 2.484, 1.5], shape_size: [1.0, 1.0, 1.0]}
