# yaml-language-server: $schema=scenario.schema.json
# Experiment 3's geometry on the numerical simulator: six quadrotors in a rectangular formation
# fly to the opposite side of the rectangle (alpha = 0.1, theta = 0.001, N_s = 10, no noise).
# Each robot is a 1.5 x 1.5 x 1 m prism to the others.
name: formation6
description: Six agents swap sides of a 6 m x 8 m rectangle (paper Fig. 6, numerical simulator).
seed: 0
model:
  kind: quadrotor
  max_speed: 2.0
  # The yaw moment the Firefly-like hexacopter can deliver at every thrust up to 2 m g
  # (rotors at most 838 rad/s); the default 0.3 N m saturates its rotors in physics.
  max_yaw_moment: 0.1
agents:
  - {id: a1, start: [-3.0, -4.0, 1.5], goal: [3.0, 4.0, 1.5], shape_size: [1.5, 1.5, 1.0]}
  - {id: a2, start: [0.0, -4.0, 1.5], goal: [0.0, 4.0, 1.5], shape_size: [1.5, 1.5, 1.0]}
  - {id: a3, start: [3.0, -4.0, 1.5], goal: [-3.0, 4.0, 1.5], shape_size: [1.5, 1.5, 1.0]}
  - {id: a4, start: [-3.0, 4.0, 1.5], goal: [3.0, -4.0, 1.5], shape_size: [1.5, 1.5, 1.0]}
  - {id: a5, start: [0.0, 4.0, 1.5], goal: [0.0, -4.0, 1.5], shape_size: [1.5, 1.5, 1.0]}
  - {id: a6, start: [3.0, 4.0, 1.5], goal: [-3.0, -4.0, 1.5], shape_size: [1.5, 1.5, 1.0]}
mpc:
  horizon: 20
  dt: 0.1
risk:
  mode: drcvar
  alpha: 0.1
  theta: 0.001
  n_samples: 10
  d_min: 0.3
prediction:
  setting: distributed
sim:
  t_final: 40.0
  plant_dt: 0.001
  goal_tolerance: 0.3
