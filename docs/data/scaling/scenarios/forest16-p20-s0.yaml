# yaml-language-server: $schema=scenario.schema.json
# 16 robots cross a 12 m field of 20 pillars in two orthogonal streams.
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: forest16
description: 16 robots cross a 12 m field of 20 pillars in two orthogonal streams.
seed: 0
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
    - {center: [1.3696, -2.3021, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.5903, -4.8347, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.1327, 4.1276, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [1.0664, 2.295, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [0.4362, 4.3507, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.1585, -4.9726, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.6318, 0.4146, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-2.0029, -0.7731, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.9721, 4.8084, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-3.649, 2.2149, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.3404, -1.422, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-1.6388, -3.4972, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-3.0048, 4.4211, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-0.001, -0.7477, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-0.8534, 2.3448, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.8529, 3.6364, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [1.1437, -4.7163, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-3.7545, -2.1167, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.2571, 2.4825, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.2375, -3.4799, 3.0], size: [0.5, 0.5, 6.0]}
