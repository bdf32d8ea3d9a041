# LQ servo without the motor state (3 weights, Table 8) on measured angle and rate — see the README's case table for the expected verdict and why.
name: pitch_lqr
description: LQR servo on measured states, 10 deg pitch step, 60 ms delay
axis: pitch
plant:
  fmu: ../fmus/quadrotor.fmu
controller: ../controllers/pitch_lqr.yaml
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
  A design that is stable only when the delay is ignored: the 3-weight LQR (Table 8, Q = diag(30, 0, 800)) is designed without motor or delay and has a -12 deg phase margin with 60 ms; flown with the delay it diverges, while the no_delay variant settles.
specs: pitch
variants:                        # the same design with the delay ignored (what its model assumes)
  - name: no_delay
    delay_s: 0.0
