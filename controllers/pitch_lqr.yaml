# LQR servo for pitch on measured angle and rate: the 3-weight design without the motor state.
# Table 8 prints this row as "LQG"; the dimensions decide (docs/design.md): a 3-weight Q is the model
# without the motor state, so it is the LQR on measured states.  Closed-loop poles -3.6 +- 4.8i, -4.4.
name: pitch_lqr
axis: pitch
type: lqr
design_model: rigid     # (2 r b_T / I) / s^2: eq. (14) without the motor lag
rate_hz: 100            # ours
source: paper
reference: "Table 8, 3-weight row (printed 'LQG')"
lq:
  Q: [30, 0, 800]       # angle, rate, integral
  R: 1000
limits:
  cmd: 0.5
