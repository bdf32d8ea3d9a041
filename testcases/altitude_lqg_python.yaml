# Altitude LQG servo (weights ours) with the Table 4 Kalman filter — see the README's case table for the expected verdict and why.
name: altitude_lqg_python
description: altitude_lqg on the Python plant instead of the FMU
axis: altitude
plant:
  python: quadrotor
controller: ../controllers/altitude_lqg.yaml
delay_s: paper
sensors:
  rate_hz: 100
  seed: 1
  noise:
    height: {variance: 3.385e-5} # rangefinder, Sec. 3.2.1 / Table 4
    acc: {variance: 0.505}       # accelerometer z, Sec. 3.2.1 / Table 4
stimulus: {kind: step, amplitude: 0.5, time_s: 1.0}
duration_s: 8.0
specs: height
