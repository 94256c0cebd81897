# 16 robots cross a 12 m field of 20 pillars in two orthogonal streams.
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: forest16
description: 16 robots cross a 12 m field of 20 pillars in two orthogonal streams.
seed: 3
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
    - {center: [-4.1435, -2.6319, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.0127, 0.8216, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.0587, -0.6687, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-0.2095, -3.4026, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [2.3458, -3.8633, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-1.0877, 0.1674, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [2.3784, 4.5627, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [1.9622, -2.0728, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.9851, 4.7346, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-2.016, -1.8601, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-0.2869, 2.7328, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.6965, 2.0697, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-2.9281, 1.3009, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.4977, -1.0607, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.2108, -2.9422, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-2.8613, 3.5864, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.6523, 2.0814, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-0.1804, -1.5728, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.9103, -4.3575, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [1.3862, 1.6892, 3.0], size: [0.5, 0.5, 6.0]}
