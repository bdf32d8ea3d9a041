# Cascade lead-lag compensator, eq. (32)-(33), on the roll rig — see the README's case table for the expected verdict and why.
name: roll_leadlag
description: Lead-lag cascade eq. (32)-(33), 10 deg roll step, 60 ms delay
axis: roll
plant:
  fmu: ../fmus/quadrotor.fmu
controller: ../controllers/roll_leadlag.yaml
delay_s: paper
sensors:
  rate_hz: 100
  seed: 1
  noise:
    angle: {variance: 2.5e-4}    # encoder-vs-IMU error variance, Fig. 25 (= Table 3 R(1,1))
    rate: {sigma: 5.236e-3}      # gyro noise, BNO055 datasheet (Sec. 3.2.1); R(2,2) is a tuning value
stimulus: {kind: step, amplitude_deg: 10, time_s: 1.0}
duration_s: 6.0
expect: fail
reason: >-
  The eq. (32)-(33) compensator reaches the final value with fluctuation, as the paper says of Fig. 35: with the 60 ms delay it overshoots about 8.6 % and settles in about 1.2 s, outside the Table 5 roll row.
specs: roll
