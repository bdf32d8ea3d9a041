# Position LQG with integrator (Table 10, Q = diag(13, 0, 10), R = 1000, poles -0.7 +- 0.89i,
# -0.77) on x/theta = -g/s^2, y/phi = g/s^2 (eq. 18-19).  Tilt limit 0.17 rad (Sec. 3.4.1).
# The position filter is driven by the tilt the roll/pitch LQG loop (controllers/roll_lqg.yaml,
# with its 60 ms delay) is predicted to fly, not by the tilt command (ours).
# Estimator noise values are ours (the paper gives none).
name: position_lqg_integrator
axis: position
type: lqg
design_model: double_integrator
rate_hz: 100
source: paper
reference: "Table 10, row with integrator; estimator ours"
lq:
  Q: [13, 0, 10]        # position, velocity, integral
  R: 1000
estimator:
  Q: 1.0e-2
  R: [1.0e-2]
  rate_hz: 100
  source: ours
  attitude_model: roll_lqg.yaml   # ours: the filter is driven by the tilt this loop would fly
limits:
  angle_rad: 0.17
