# The spec table. Rows roll, pitch, yaw and height are the paper's Table 5; `position` is ours
# (Sec. 3.4.1 asks for a 4~6 s settling time on a 1 m step and limits the angle command to 0.17 rad;
# the paper prints no overshoot or effort spec for it). The command limit 0.5 is the paper's manual cap
# (Sec. 3.3.1). Schema: bench/cases/specs.py.
#
# settling_abs_tol (ours) is the absolute floor of the settling band, max(2 % of the step, floor)
# (docs/design.md): the 1-sigma of the sensor that measures the response — sqrt(2.5e-4) rad = 0.9 deg for
# attitude (Table 3 R(1,1), the measured encoder-vs-IMU error of Fig. 25), sqrt(3.385e-5) m for height
# (Table 4), our 0.02 m for position. A band tighter than the sensor resolves cannot be verified in
# flight, and in simulation the noise fed back through the loop keeps the true angle wandering by a
# few tenths of a degree.
#
# A range (min..max) passes when the value is <= max; below min is reported as a note, not a failure
# (docs/design.md). `drift` is the regression tolerance per metric: a metric that moves by more than it from
# the baseline is reported as drift even when its spec still passes (values ours).
version: 1
rows:
  roll:
    source: paper Table 5 (roll and pitch)
    settling_time_s: {min: 0.7, max: 1.0}
    overshoot_pct: {max: 5.0}
    control_effort: {max: 0.3}
    command_limit: 0.5
    settling_abs_tol: 0.0158
  pitch:
    source: paper Table 5 (roll and pitch)
    settling_time_s: {min: 0.7, max: 1.0}
    overshoot_pct: {max: 5.0}
    control_effort: {max: 0.3}
    command_limit: 0.5
    settling_abs_tol: 0.0158
  yaw:
    source: paper Table 5
    settling_time_s: {min: 1.0, max: 3.0}
    overshoot_pct: {max: 5.0}
    control_effort: {max: 0.3}
    command_limit: 0.5
    settling_abs_tol: 0.0158
  height:
    source: paper Table 5 (effort is |f_tCMD - hover|)
    settling_time_s: {min: 1.0, max: 3.0}
    overshoot_pct: {max: 5.0}
    control_effort: {max: 0.3}
    command_limit: 0.5
    settling_abs_tol: 0.0058
  position:
    source: ours, from Sec. 3.4.1 (settling 4~6 s for a 1 m step; angle command <= 0.17 rad)
    settling_time_s: {min: 4.0, max: 6.0}
    overshoot_pct: {max: 10.0}
    control_effort: {max: 0.17}
    command_limit: 0.17
    settling_abs_tol: 0.02
drift:
  settling_time_s: {abs: 0.02}
  rise_time_s: {abs: 0.02}
  overshoot_pct: {abs: 0.5}
  undershoot_pct: {abs: 0.5}
  control_effort: {rel: 0.02, abs: 0.002}
  effort_variation: {rel: 0.05, abs: 0.01}
  saturation_fraction: {abs: 0.01}
