# Position LQG WITHOUT integrator (Table 10, first row) as the outer loop over the motor-aware
# roll/pitch LQG and an altitude hold, free 6-DOF flight, 1 m step north. Position noise is ours (the paper gives none).
name: position_lqg_step_no_integrator
description: Position LQG without integrator (Table 10 row 1), 1 m step in x
axis: position
plant:
  fmu: ../fmus/quadrotor.fmu
  rig: free
controller: ../controllers/position_lqg.yaml
inner:
  roll: ../controllers/roll_lqg.yaml
  pitch: ../controllers/pitch_lqg.yaml
  altitude: ../controllers/altitude_lqg.yaml
delay_s: paper
sensors:
  rate_hz: 100
  seed: 3
  noise:
    angle: {variance: 2.5e-4}
    rate: {sigma: 5.236e-3}      # gyro, datasheet (Sec. 3.2.1)
    height: {variance: 3.385e-5}
    acc: {variance: 0.505}
    x: {sigma: 0.02}             # ours
    y: {sigma: 0.02}             # ours
stimulus: {kind: step, amplitude: 1.0, time_s: 1.0}
duration_s: 12.0
expect: fail
reason: >-
  Well damped (about 1.3 % overshoot) but slow over the real attitude loop: it settles into the 2 cm
  band in about 6.5 s, just outside our 4~6 s position row (Sec. 3.4.1).
specs: position
