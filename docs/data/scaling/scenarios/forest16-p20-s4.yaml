# 16 robots cross a 12 m field of 20 pillars in two orthogonal streams.
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: forest16
description: 16 robots cross a 12 m field of 20 pillars in two orthogonal streams.
seed: 4
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {start: [-8.0, -4.8, 1.5], goal: [8.0, -4.8, 1.5], id: a1, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-8.0, -3.4286, 1.5], goal: [8.0, -3.4286, 1.5], id: a2, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-8.0, -2.0571, 1.5], goal: [8.0, -2.0571, 1.5], id: a3, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-8.0, -0.6857, 1.5], goal: [8.0, -0.6857, 1.5], id: a4, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-8.0, 0.6857, 1.5], goal: [8.0, 0.6857, 1.5], id: a5, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-8.0, 2.0571, 1.5], goal: [8.0, 2.0571, 1.5], id: a6, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-8.0, 3.4286, 1.5], goal: [8.0, 3.4286, 1.5], id: a7, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-8.0, 4.8, 1.5], goal: [8.0, 4.8, 1.5], id: a8, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-4.45, -8.0, 1.5], goal: [-4.45, 8.0, 1.5], id: a9, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-3.0786, -8.0, 1.5], goal: [-3.0786, 8.0, 1.5], id: a10, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-1.7071, -8.0, 1.5], goal: [-1.7071, 8.0, 1.5], id: a11, shape_size: [1.0, 1.0, 1.0]}
  - {start: [-0.3357, -8.0, 1.5], goal: [-0.3357, 8.0, 1.5], id: a12, shape_size: [1.0, 1.0, 1.0]}
  - {start: [1.0357, -8.0, 1.5], goal: [1.0357, 8.0, 1.5], id: a13, shape_size: [1.0, 1.0, 1.0]}
  - {start: [2.4071, -8.0, 1.5], goal: [2.4071, 8.0, 1.5], id: a14, shape_size: [1.0, 1.0, 1.0]}
  - {start: [3.7786, -8.0, 1.5], goal: [3.7786, 8.0, 1.5], id: a15, shape_size: [1.0, 1.0, 1.0]}
  - {start: [5.15, -8.0, 1.5], goal: [5.15, 8.0, 1.5], id: a16, shape_size: [1.0, 1.0, 1.0]}
world:
  obstacles:
    - {center: [4.4306, 0.1133, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.7624, -4.1916, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [1.0736, -1.2351, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.019, -3.2547, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-0.695, 2.8895, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.6893, 4.2903, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-3.2231, 1.0885, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [2.0486, 4.428, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [0.0023, 4.5858, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-1.5006, -2.7623, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-2.3217, 4.2977, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-3.9253, -1.0781, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-2.6652, -4.2128, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [2.8773, 1.2178, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-1.2966, -0.0069, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [0.6826, 1.1711, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.3316, -1.4621, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.3775, 2.8945, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.9362, 2.1262, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [2.2843, -4.9674, 3.0], size: [0.5, 0.5, 6.0]}
