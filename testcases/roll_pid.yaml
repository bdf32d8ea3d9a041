# Cascade PID (Fig. 7, Table 6) on the roll rig — see the README's case table for the expected verdict and why.
name: roll_pid
description: Cascade PID, Table 6 gains, 10 deg roll step, 60 ms delay
axis: roll
plant:
  fmu: ../fmus/quadrotor.fmu
controller: ../controllers/roll_pid.yaml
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
  Unstable with the 60 ms delay: the Table 6 gains leave a -2 deg phase margin on eq. (28) with the delay (bench design controllers/roll_pid.yaml --delay 0.06), and the simulation diverges into the ±0.5 command limit. The paper tuned these gains online on the real vehicle.
specs: roll
