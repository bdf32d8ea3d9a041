# LQ servo without the motor state (Table 9) on the yaw rig — see the README's case table for the expected verdict and why.
name: yaw_lqr
description: LQR servo on measured states, 10 deg yaw step, 60 ms delay
axis: yaw
plant:
  fmu: ../fmus/quadrotor.fmu
controller: ../controllers/yaw_lqr.yaml
delay_s: paper
sensors:
  rate_hz: 100
  seed: 1
  noise:
    angle: {variance: 2.5e-4}    # encoder-vs-IMU error variance, Fig. 25 (= Table 3 R(1,1))
    rate: {sigma: 5.236e-3}      # gyro noise, BNO055 datasheet (Sec. 3.2.1); R(2,2) is a tuning value
stimulus: {kind: step, amplitude_deg: 10, time_s: 1.0}
duration_s: 8.0
expect: fail
reason: >-
  The 3-weight yaw LQR (Table 9, Q = diag(40, 0, 800)) overshoots about 5.9 % with the 60 ms delay, just outside Table 5's < 5 %.
specs: yaw
