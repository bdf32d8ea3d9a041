# Position LQG without integrator (Table 10, Q = diag(10, 8), R = 1000, poles -0.83 +- 0.55i) on
# x/theta = -g/s^2, y/phi = g/s^2 (eq. 18-19).  Outputs roll_ref/pitch_ref limited to 0.17 rad
# (Sec. 3.4.1).  The position filter is driven by the tilt the roll/pitch LQG loop
# (controllers/roll_lqg.yaml, with its 60 ms delay) is predicted to fly (ours).
# Estimator noise values are ours (the paper gives none): tilt-command noise
# variance 1e-2 rad^2, position measurement variance 1e-2 m^2.
name: position_lqg
axis: position
type: lqg
design_model: double_integrator
rate_hz: 100
source: paper
reference: "Table 10, row without integrator; estimator ours"
lq:
  Q: [10, 8]            # position, velocity
  R: 1000
  integrator: false
estimator:
  Q: 1.0e-2
  R: [1.0e-2]
  rate_hz: 100
  source: ours
  attitude_model: roll_lqg.yaml   # ours: the filter is driven by the tilt this loop would fly
limits:
  angle_rad: 0.17
