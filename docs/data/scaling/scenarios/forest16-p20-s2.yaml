# yaml-language-server: $schema=scenario.schema.json
# 16 robots cross a 12 m field of 20 pillars in two orthogonal streams.
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: forest16
description: 16 robots cross a 12 m field of 20 pillars in two orthogonal streams.
seed: 2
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
    - {center: [-2.3839, -2.0151, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.1423, -4.0808, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [1.001, 2.2856, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-3.121, -4.4485, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-2.2503, 1.5743, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [0.6227, -3.4994, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.6744, 1.8306, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-1.8185, 4.2422, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [1.4444, -0.9346, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.6212, -0.6181, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.8009, 3.33, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.0059, -0.4942, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [0.0401, 4.3734, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.6476, -2.7337, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.0963, 4.6187, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.4057, -2.9094, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-0.3003, 0.8849, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [2.369, 3.8218, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-0.3168, -1.4495, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.5535, 1.2291, 3.0], size: [0.5, 0.5, 6.0]}
