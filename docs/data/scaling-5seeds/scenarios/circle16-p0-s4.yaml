# yaml-language-server: $schema=scenario.schema.json
# 16 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
# Written by `riskmpc scenario`; every setting not given here takes its default.
name: circle16
description: 16 robots swap to the antipodal points of a circle of radius 8.00 m (the RVO2 / MADER benchmark).
seed: 4
model: {kind: quadrotor, max_speed: 2.0}
sim: {t_final: 49.0, goal_tolerance: 0.3}
agents:
  - {id: a1, start: [8.0886, 0.0023, 1.5], goal: [-7.9048, -0.0838, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a2, start: [7.4125, 3.0368, 1.5], goal: [-7.3307, -3.1266, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a3, start: [5.7312, 5.6656, 1.5], goal: [-5.5764, -5.6614, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a4, start: [3.0476, 7.4488, 1.5], goal: [-2.9646, -7.4171, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a5, start: [0.0938, 8.0858, 1.5], goal: [-0.0645, -7.9782, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a6, start: [-3.0205, 7.4796, 1.5], goal: [3.0946, -7.4644, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a7, start: [-5.6573, 5.6556, 1.5], goal: [5.6569, -5.5651, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a8, start: [-7.421, 3.0062, 1.5], goal: [7.3955, -3.0332, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a9, start: [-7.9122, 0.0164, 1.5], goal: [7.9536, 0.086, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a10, start: [-7.3927, -3.0263, 1.5], goal: [7.3862, 3.0049, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a11, start: [-5.6183, -5.6027, 1.5], goal: [5.595, 5.6488, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a12, start: [-3.0891, -7.4569, 1.5], goal: [3.0057, 7.4835, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a13, start: [0.0768, -8.0235, 1.5], goal: [0.0479, 7.9084, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a14, start: [3.1445, -7.3836, 1.5], goal: [-2.9974, 7.3462, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a15, start: [5.6321, -5.6872, 1.5], goal: [-5.5624, 5.6427, 1.5], shape_size: [1.0, 1.0, 1.0]}
  - {id: a16, start: [7.391, -2.9703, 1.5], goal: [-7.3104, 3.0405, 1.5], shape_size: [1.0, 1.0, 1.0]}
