# The paper's section V simulation (MODEL.md's table). Values the paper leaves open are
# marked "chosen:" with the reason. Units: m, s, rad, rad/s.
name: paper
description: Section V of the paper - 5x5 RF grid over 16x16 m, range 4 m, 60 s at 0.1 s.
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
  peak: 1.0              # m_bar
  range: 4.0             # d_bar, m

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
