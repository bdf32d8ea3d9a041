# Altitude cascade compensator -- ours, not a reproduction: the paper shows one (Fig. 42) but gives
# no equation.  Designed on 313.5 / (s^2 (s + 15.36)) in height (up; eq. 31 with z = -height) to
# Table 5's height row: continuous design settles a 1 m step in 2.2 s, no overshoot, peak
# |f_tCMD - hover| 0.23.  Inner: PI on climb rate with a 60 rad/s roll-off; outer: P on height.
# The output is the absolute f_tCMD = hover (eq. 13) + the limited correction.
name: altitude_leadlag
axis: altitude
type: leadlag
design_model: motor
rate_hz: 100
source: ours
reference: "designed to Table 5 (height row)"
compensator:
  inner: {gain: 12, zeros: [-0.2], poles: [0, -60]}   # 0.2 (s+0.2) / (s (s/60 + 1))
  outer: {gain: 1.2}
  method: tustin
limits:
  cmd: 0.5              # limit of f_tCMD - hover
