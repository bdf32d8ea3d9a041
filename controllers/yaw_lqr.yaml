# LQR servo for yaw on measured angle and rate: Table 9's 3-weight row (printed "LQG").
# The paper prints poles -1.1 +- 1.5i, -1.3; these weights give -1.28 +- 2.03i, -2.23
# (bench design --paper-tables: an integral weight of 100 instead of 800 reproduces the print).
name: yaw_lqr
axis: yaw
type: lqr
design_model: rigid     # (4 b_d / I_zz) / s^2
rate_hz: 100            # ours
source: paper
reference: "Table 9, 3-weight row (printed 'LQG')"
lq:
  Q: [40, 0, 800]
  R: 1000
limits:
  cmd: 0.5
