# LQG servo for yaw: Table 9's 4-weight row (printed "LQR") on the Table 3 yaw Kalman filter.
# The paper prints poles -1.1 +- 1.5i, -1.3, -15.4; these weights give -1.50 +- 2.53i, -2.88,
# -15.36 (see bench design --paper-tables).  On the delayed linear plant these weights give
# 7.6 % overshoot for a 10 deg step (Table 5 yaw: < 5 %); an integral weight of 100, which
# reproduces the printed poles, gives 1.0 % and 2.8 s.  The published weights are kept.
name: yaw_lqg
axis: yaw
type: lqg
design_model: motor     # 220.6 / (s^2 (s + 15.36)), eq. (30)
rate_hz: 100            # ours
source: paper
reference: "Table 9, 4-weight row (printed 'LQR'); Table 3 estimator"
lq:
  Q: [40, 0, 0, 3000]
  R: 1000
  predict_delay: true   # ours, as for roll
estimator:
  Q: 1.0e-2
  R: [2.5e-4, 5.0e-2]
  rate_hz: 100
  source: paper
  reference: "Table 3 (poles -15.2, -6.9 +- 6.7i)"
limits:
  cmd: 0.5
