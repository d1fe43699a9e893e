# A circle of radius 5 m about the origin on the paper's grid, with the nominal from the
# Kanayama tracking law started 1 m off the circle, the discrete Riccati recursion, and
# the paper's bounded ("ball") noise statement instead of Gaussian noise.
name: circle
description: Circle r = 5 m, tracking-law nominal from an offset start, discrete Riccati, bounded noise.
seed: 1
time: {horizon: 60.0, dt: 0.1}
sensors:
  grid: {x: [-8.0, 8.0], y: [-8.0, 8.0], count: 5}
sensing: {peak: 1.0, range: 4.0}
noise:
  actuator: {model: bounded, mean: 0.0, radius: 0.2}
  measurement: {model: bounded, mean: 0.0, radius: 0.4}
trajectory: {type: circle, center: [0.0, 0.0], radius: 5.0, speed: 0.4, phase: -1.5707963267948966}
nominal:
  method: tracking
  start: [0.0, -6.0, 0.0]          # 1 m outside the circle's start (0, -5)
controller: {riccati: discrete, Q: [1.0, 1.0, 0.5], R: [0.05, 0.05], Pf: [1.0, 1.0, 0.5]}
estimator:
  initial_estimate: [0.5, -6.5, 0.1]
  initial_covariance: [0.5, 0.5, 0.02]
