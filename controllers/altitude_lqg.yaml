# Altitude LQG servo -- weights ours, not a reproduction (the paper gives none), designed to
# Table 5's height row on 313.5 / (s^2 (s + 15.36)) in height (up): Q = diag(100, 0, 0, 1000),
# R = 1000 gives poles -1.68 +- 2.40i, -2.39, -15.37; a 1 m step settles in 2.3 s with 2.8 %
# overshoot and peak |f_tCMD - hover| 0.11 (continuous design).  Estimator: Table 4
# (rangefinder and accelerometer, poles -28.8, -6.9 +- 7.4i).  Output: absolute f_tCMD.
name: altitude_lqg
axis: altitude
type: lqg
design_model: motor
rate_hz: 100
source: ours
reference: "weights ours (Table 5 height row); estimator Table 4"
lq:
  Q: [100, 0, 0, 1000]  # height, climb rate, acceleration, integral
  R: 1000
estimator:
  Q: 3.0e-3
  R: [3.385e-5, 0.505]  # rangefinder [m^2], accelerometer [m^2/s^4] variances
  rate_hz: 100
  source: paper
  reference: "Table 4"
limits:
  cmd: 0.5
