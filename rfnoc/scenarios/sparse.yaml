# A sparse 3 x 3 grid with a 3.5 m range: between sensors the robot hears nothing and
# dead-reckons on its EKF prediction until it reaches the next sensor.
name: sparse
description: Sparse 3x3 grid, range 3.5 m - the robot goes blind between sensors.
seed: 1
time: {horizon: 60.0, dt: 0.1}
sensors:
  grid: {x: [-8.0, 8.0], y: [-8.0, 8.0], count: 3}
sensing: {peak: 1.0, range: 3.5}
noise:
  actuator: {model: gaussian, mean: 0.0, std: 0.1}
  measurement: {model: gaussian, mean: 0.0, std: 0.2}
trajectory: {type: line, start: [-7.0, -1.0], heading: 0.0, speed: 0.23}
nominal: {method: flatness, start: [-7.0, -1.0, 0.0]}
controller: {riccati: continuous, Q: [1.0, 1.0, 0.5], R: [0.05, 0.05], Pf: [1.0, 1.0, 0.5]}
estimator:
  initial_estimate: [-7.3, -1.3, 0.05]
  initial_covariance: [0.25, 0.25, 0.01]
