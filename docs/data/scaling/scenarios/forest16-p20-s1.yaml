# yaml-language-server: $schema=scenario.schema.json
# 16 robots cross a 12 m field of 20 pillars in two orthogonal streams.
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: forest16
description: 16 robots cross a 12 m field of 20 pillars in two orthogonal streams.
seed: 1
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
    - {center: [0.1182, 4.5046, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-3.5584, 4.4865, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-1.8817, -0.7667, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.277, -0.908, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [0.4959, -4.7244, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-1.7027, 2.8843, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-2.9654, -2.3769, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.6166, 2.2479, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [0.4123, -2.2311, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [1.2349, 2.7668, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.6041, 0.2859, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-3.0868, -4.1845, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-2.8478, 1.3933, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.0505, 4.6367, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [2.6852, -2.8833, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.9614, -2.5678, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [-4.8317, -1.9649, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [3.0604, 1.3032, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [0.2922, 1.1158, 3.0], size: [0.5, 0.5, 6.0]}
    - {center: [4.3875, -4.7738, 3.0], size: [0.5, 0.5, 6.0]}
