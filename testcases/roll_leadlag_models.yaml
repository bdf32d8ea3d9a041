# The paper's caution (Sec. 3.3.4, Fig. 38): the eq. (32)-(33) compensator flown on the detailed plant
# (nonlinear FMU, motor lag, 60 ms delay) and on the simplified plants the design is tempting to
# check on: no delay, and neither delay nor motor. The result's `variants` says how far each one's
# response is from the detailed plant's.
name: roll_leadlag_models
description: Lead-lag eq. (32)-(33) on the detailed plant vs simplified plants (Fig. 38)
axis: roll
plant:
  fmu: ../fmus/quadrotor.fmu
controller: ../controllers/roll_leadlag.yaml
delay_s: paper
sensors:
  rate_hz: 100
  seed: 1
  noise:
    angle: {variance: 2.5e-4}
    rate: {sigma: 5.236e-3}      # gyro, datasheet (Sec. 3.2.1)
stimulus: {kind: step, amplitude_deg: 10, time_s: 1.0}
duration_s: 6.0
expect: fail
reason: >-
  On the detailed plant the eq. (32)-(33) compensator overshoots about 8.6 % and settles in about 1.2 s (Table 5: < 5 %, <= 1 s); the simplified plants (variants) respond differently, which is the paper's Fig. 38 point.
specs: roll
variants:
  - name: no_delay
    delay_s: 0.0
  - name: no_delay_no_motor
    plant: {python: linear_axis, motor: false}
    delay_s: 0.0
