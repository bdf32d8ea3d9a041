# The paper's 1 m square trajectory (Sec. 3.4.2) flown by the position LQG with integrator (Table 10).
# Metrics are measured on the first leg (north); every corner is an event in the result.
name: position_lqg_square
description: Position LQG with integrator (Table 10), 1 m square, 8 s per side
axis: position
plant:
  fmu: ../fmus/quadrotor.fmu
  rig: free
controller: ../controllers/position_lqg_integrator.yaml
inner:
  roll: ../controllers/roll_lqg.yaml
  pitch: ../controllers/pitch_lqg.yaml
  altitude: ../controllers/altitude_lqg.yaml
delay_s: paper
sensors:
  rate_hz: 100
  seed: 4
  noise:
    angle: {variance: 2.5e-4}
    rate: {sigma: 5.236e-3}      # gyro, datasheet (Sec. 3.2.1)
    height: {variance: 3.385e-5}
    acc: {variance: 0.505}
    x: {sigma: 0.02}             # ours
    y: {sigma: 0.02}             # ours
stimulus: {kind: square, side_m: 1.0, leg_s: 8.0, time_s: 1.0}
duration_s: 33.0
expect: fail
reason: >-
  Same lightly damped Table 10 integrator loop as position_lqg_step: each leg overshoots and keeps swinging outside the 2 cm band before the next corner.
specs: position
