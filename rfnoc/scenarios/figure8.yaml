# A figure-eight over the centre of the paper's field, one loop in 60 s.
name: figure8
description: Lemniscate 10 x 3 m about the origin, one loop.
seed: 1
time: {horizon: 60.0, dt: 0.1}
sensors:
  grid: {x: [-8.0, 8.0], y: [-8.0, 8.0], count: 5}
sensing: {peak: 1.0, range: 4.0}
trajectory: {type: lemniscate, center: [0.0, 0.0], half_width: 5.0, half_height: 3.0, period: 60.0}
nominal: {method: flatness, start: [0.0, 0.0, 0.5404195002705842]}   # heading atan2(3, 5) of q_d(0)
controller: {riccati: continuous, Q: [1.0, 1.0, 0.5], R: [0.05, 0.05], Pf: [1.0, 1.0, 0.5]}
estimator:
  initial_estimate: [0.5, -0.5, 0.8]
  initial_covariance: [0.5, 0.5, 0.02]
