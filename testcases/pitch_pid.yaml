# Cascade PID (Fig. 7, Table 6) on the pitch rig — see the README's case table for the expected verdict and why.
name: pitch_pid
description: Cascade PID, Table 6 gains, 10 deg pitch step, 60 ms delay
axis: pitch
plant:
  fmu: fmus/quadrotor.fmu
controller: controllers/pitch_pid.yaml
delay_s: paper
sensors:
  rate_hz: 100
  seed: 1
  noise:
    angle: {variance: 2.5e-4}    # Table 3 R(1,1)
    rate: {variance: 5.0e-2}     # Table 3 R(2,2)
stimulus: {kind: step, amplitude_deg: 10, time_s: 1.0}
duration_s: 6.0
specs: pitch
