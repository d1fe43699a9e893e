# The paper scenario with sensing.model: log_distance (docs: "Sensing models"): the range emerges
# from the sensitivity (here d50 = 3.98 m, near the paper's 4 m). Units: m, s, rad, rad/s, dB, dBm.
name: radio
description: The paper's loop with a path-loss radio (BLE-like, -40 dBm at 1 m) in place of the quartic.
seed: 1

time:
  horizon: 60.0
  dt: 0.1

robot:
  wheel_radius: 0.0825   # r = 8.25 cm
  wheel_base: 0.30       # l = 30 cm, full axle length
  u_max_right: 10.0      # rad/s
  u_max_left: 10.0

sensors:
  grid:                  # 25 sensors uniformly placed: 5 x 5 from -8 to 8 m on both axes
    x: [-8.0, 8.0]
    y: [-8.0, 8.0]
    count: 5

sensing:
  model: log_distance
  rss_at_ref: -40.0      # dBm at ref_distance (1 m)
  exponent: 2.5          # path-loss exponent n
  shadowing_std: 3.0     # dB, log-normal
  sensitivity: -55.0     # dBm: half the packets are heard at d50 = 10^(15/25) = 3.98 m
  packet_loss: 0.05
  quantization: 1.0      # integer dBm readings, as BLE stacks report them
  height: 0.5            # m, sensors above the robot's antenna

noise:
  actuator: {model: gaussian, mean: 0.0, std: 0.1}      # rad/s on each wheel
  measurement: {model: gaussian, mean: 0.0, std: 0.2}

# chosen: the paper does not give q_d. A sinusoid that leaves the nominal start (-6, -2)
# tangent to heading 0 and crosses the field eastward in 60 s (0.2 m/s along x, wheels
# at 2-4 rad/s, well inside the limits).
trajectory:
  type: sinusoid
  start: [-6.0, -2.0]
  heading: 0.0
  speed: 0.2
  amplitude: 1.5
  wavelength: 8.0

nominal:
  method: flatness       # the robot starts on q_d(0), where feed-forward is exact
  start: [-6.0, -2.0, 0.0]

# chosen: 1 m of position error weighs like ~4.5 rad/s of wheel correction; heading
# weighted half as much as position; terminal weight equal to Q.
controller:
  riccati: continuous    # the paper's differential Riccati equation
  Q: [1.0, 1.0, 0.5]
  R: [0.05, 0.05]
  Pf: [1.0, 1.0, 0.5]

estimator:
  initial_estimate: [-7.0, -3.0, 0.0995]   # (-7, -3) m, 5.7 deg
  # chosen: the initial error (1 m, 1 m, 5.7 deg) is one standard deviation.
  initial_covariance: [1.0, 1.0, 0.01]
