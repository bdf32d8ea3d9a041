# HIL acceptance case (issue 7): the headline roll LQG (controllers/roll_lqg.yaml, as in roll_lqg.yaml)
# flown against the emulated rig in its own process — DroneCAN ESCs behind slcan on a pty pair, a
# BNO055 on a second pty paced at 115200 baud, the paper's quadrotor on the roll rig (Fig. 31a) with the
# vehicle's 60 ms command delay (Sec. 3.1.5) — at 100 Hz for 10 s, a 10° roll step, Table 5 roll row.
# On real hardware: delete `emulated`, set can.channel (and `interface: socketcan`, `channel: can0` on
# Linux) and imu.port.  The session removes the case's simulated delay block and sensor noise (both
# are physical on a rig) and steps the master at the loop period.
name: hil_roll_emulated
description: Roll LQG against the emulated rig (slcan + BNO055 over ptys), 10 deg step, Table 5 roll row
axis: roll
plant:
  python: quadrotor              # its ports are the bridge's ports; the emulated rig runs the same plant
controller: ../controllers/roll_lqg.yaml
stimulus: {kind: step, amplitude_deg: 10, time_s: 2.0}
duration_s: 10.0
specs: roll
hil:
  rate_hz: 100                   # BNO055 fusion rate
  emulated:
    faults: []                   # e.g. [imu_silent@3] — see `bench emulate rig --help`
  can: {interface: slcan, bitrate: 1000000}   # channel comes from the emulated rig
  esc: {protocol: dronecan, node_id: 100, priority: 16, motors: [0, 1, 2, 3]}
  imu: {baud: 115200, mode: ndof}
  limits: {max_command: 1.0, ramp_per_s: 20.0}
  envelope: {max_roll_rad: 0.785, max_pitch_rad: 0.785, max_rate_rad_s: 6.0}   # attitude_limit (45 deg)
