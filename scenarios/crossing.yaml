# yaml-language-server: $schema=scenario.schema.json
# Experiment 1 of the paper: two quadrotors cross each other on a straight path (distributed
# setting, alpha = 0.1, theta = 0.001, N_s = 10, T = 20). Each robot is a point to itself and a
# 2 m square prism of very long vertical extent to the other (planar avoidance).
name: crossing
description: Two agents swap ends of a 12 m straight path (paper Fig. 3).
seed: 0
model:
  kind: quadrotor
  max_speed: 2.0
agents:
  - id: a1
    start: [-6.0, -0.2, 1.0]
    goal: [6.0, -0.2, 1.0]
    shape_size: [2.0, 2.0, 100.0]
  - id: a2
    start: [6.0, 0.2, 1.0]
    goal: [-6.0, 0.2, 1.0]
    shape_size: [2.0, 2.0, 100.0]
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
  t_final: 30.0
  plant_dt: 0.001
  goal_tolerance: 0.25
