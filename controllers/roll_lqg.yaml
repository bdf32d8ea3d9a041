# LQG servo for roll: the motor-aware 4-weight design (Table 8's row printed "LQR"; docs/design.md
# explains the label swap) on the estimates of the Table 3 Kalman filter.  Closed-loop poles
# -4.3 +- 6.1i, -5.4, -15.6.  predict_delay (ours): the servo predicts the state across the 60 ms
# delay from the commands still in flight. Without it this design settles in 0.72 s on the delayed
# linear plant in the spec table's band and passes; only a strict 2 % band (1.10 s) puts it above
# Table 5's 1 s, and the predictor brings that to 0.78 s (tests/control).
name: roll_lqg
axis: roll
type: lqg
design_model: motor     # 2687 / (s^2 (s + 15.36)), eq. (28)-(29)
rate_hz: 100            # ours
source: paper
reference: "Table 8, 4-weight row (printed 'LQR'); Table 3 estimator"
lq:
  Q: [80, 0, 0, 3000]   # angle, rate, motor acceleration, integral
  R: 1000
  predict_delay: true   # ours
estimator:
  Q: 1.0e-2
  R: [2.5e-4, 5.0e-2]   # angle [rad^2], rate [rad^2/s^2] variances
  rate_hz: 100          # ours
  source: paper
  reference: "Table 3 (poles -14.2, -24.6 +- 24.4i)"
limits:
  cmd: 0.5
