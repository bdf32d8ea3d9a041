# The headline case: the motor-aware LQG (4 weights, Q = diag(80, 0, 0, 3000), R = 1000 — the row
# Table 8 prints as "LQR"; docs/design.md explains the label swap) with the Table 3 Kalman filter, on the
# nonlinear quadrotor FMU on the roll rig (Fig. 31a), with the measured 60 ms command delay
# (Sec. 3.1.5) and the paper's sensor noise (Sec. 3.2.1), flying a 10° roll step.
name: roll_lqg
description: Motor-aware LQG servo, 10 deg roll step, 60 ms delay, Table 5 roll row
axis: roll
plant:
  fmu: ../fmus/quadrotor.fmu        # built from fmus/quadrotor/ on first use
controller: ../controllers/roll_lqg.yaml
delay_s: paper                   # 0.06 s from fmus/quadrotor/params.yaml
sensors:
  rate_hz: 100                   # the paper logged at 100 Hz
  seed: 1
  noise:
    angle: {variance: 2.5e-4}    # encoder-vs-IMU error variance, Fig. 25 (= Table 3 R(1,1))
    rate: {sigma: 5.236e-3}      # gyro noise, BNO055 datasheet (Sec. 3.2.1); R(2,2) is a tuning value
stimulus: {kind: step, amplitude_deg: 10, time_s: 1.0}
duration_s: 6.0
step_s: 0.001
specs: roll
