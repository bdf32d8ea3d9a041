# Motor-aware LQG servo (Table 9, 4 weights) with the Table 3 yaw Kalman filter — see the README's case table for the expected verdict and why.
name: yaw_lqg
description: Motor-aware LQG, 10 deg yaw step, 60 ms delay
axis: yaw
plant:
  fmu: ../fmus/quadrotor.fmu
controller: ../controllers/yaw_lqg.yaml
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
  Table 9's printed weights (Q = diag(40, 0, 0, 3000)) overshoot about 11 % on the FMU with the 60 ms delay (7.6 % on the linear plant); the printed Table 9 poles reproduce only with an integral weight of 100 (bench design --paper-tables).
specs: yaw
