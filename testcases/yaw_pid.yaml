# Cascade PID (Fig. 7, Table 7) on the yaw rig — see the README's case table for the expected verdict and why.
name: yaw_pid
description: Cascade PID, Table 7 gains, 10 deg yaw step, 60 ms delay
axis: yaw
plant:
  fmu: ../fmus/quadrotor.fmu
controller: ../controllers/yaw_pid.yaml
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
  The Table 7 gains with the 60 ms delay overshoot about 23 % and settle in about 5.5 s, outside the Table 5 yaw row (the paper reports an overdamped flight response).
specs: yaw
