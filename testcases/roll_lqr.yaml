# LQ servo without the motor state (3 weights, Table 8) on measured angle and rate — see the README's case table for the expected verdict and why.
name: roll_lqr
description: LQR servo on measured states, 10 deg roll step, 60 ms delay
axis: roll
plant:
  fmu: fmus/quadrotor.fmu
controller: controllers/roll_lqr.yaml
delay_s: paper
sensors:
  rate_hz: 100
  seed: 1
  noise:
    angle: {variance: 2.5e-4}    # Table 3 R(1,1)
    rate: {variance: 5.0e-2}     # Table 3 R(2,2)
stimulus: {kind: step, amplitude_deg: 10, time_s: 1.0}
duration_s: 6.0
specs: roll
