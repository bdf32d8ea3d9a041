# The headline design under a fault and a gust (values ours): motor 1 (right, +y) loses 20 % of its
# thrust at t = 6 s, and a 0.05 N·m roll torque pulse (eq. 4's tau_w) hits at t = 9 s for 0.5 s. The
# spec is checked on the 10° step (window 4 s, before the fault); the log shows the fault, the gust
# and the LQG's integrator pulling the angle back (events on /bench/events).
name: roll_lqg_fault
description: roll_lqg with a motor 1 efficiency drop to 0.8 at 6 s and a roll torque gust at 9 s
axis: roll
plant:
  fmu: ../fmus/quadrotor.fmu
controller: ../controllers/roll_lqg.yaml
delay_s: paper
sensors:
  rate_hz: 100
  seed: 2
  noise:
    angle: {variance: 2.5e-4}    # encoder-vs-IMU error variance, Fig. 25 (= Table 3 R(1,1))
    rate: {sigma: 5.236e-3}      # gyro noise, BNO055 datasheet (Sec. 3.2.1)
stimulus: {kind: step, amplitude_deg: 10, time_s: 1.0, window_s: 4.0}
faults:
  - {time_s: 6.0, motor: 1, efficiency: 0.8}
disturbances:
  - {time_s: 9.0, duration_s: 0.5, torque_nm: [0.05, 0.0, 0.0]}
duration_s: 14.0
specs: roll
