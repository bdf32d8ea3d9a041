# Position LQG with integrator (Table 10) as the outer loop over the motor-aware roll/pitch LQG and an
# altitude hold, free 6-DOF flight, 1 m step north. Position noise is ours (the paper gives none).
name: position_lqg_step
description: Position LQG with integrator (Table 10), 1 m step in x, angle command <= 0.17 rad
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
  Over the real attitude loop the Table 10 integrator design is lightly damped: about 7 % overshoot and a slow ±4 % swing that stays outside the 2 cm settling band for the whole 11 s window.
specs: position
