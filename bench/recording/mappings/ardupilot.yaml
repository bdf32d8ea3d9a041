# ArduPilot (ArduCopter) DataFlash -> bench's vehicle signals (bench log import FILE.bin -o OUT.mcap).
# ArduPilot uses bench's frames: earth north-east-down, body front-right-down. ATT and RATE log
# degrees and degrees per second (scaled to rad, rad/s here); IMU logs rad/s and m/s^2 (FMTU units).
# RATE.ROut/POut/YOut are the rate controllers' normalised outputs in [-1, 1] (torque commands),
# CTUN.ThO the throttle output in [0, 1]; motor outputs are RCOU PWM in microseconds, mapped to
# [0, 1] as (PWM - 1000) / 1000 (ArduPilot's default MOT_PWM_MIN/MAX; change offset/scale for
# yours). Motor order is ArduCopter's (quad X: 1 front right, 2 rear left, 3 front left, 4 rear
# right; bench's params.yaml is a "+" frame: give your vehicle's geometry before a vehicle-level
# diagnosis).
source: ardupilot
description: ArduCopter DataFlash messages
clock: [IMU, ATT]
signals:
  phi:
    unit: rad
    from:
      - {topic: ATT, field: Roll, scale: 0.017453292519943295}
  theta:
    unit: rad
    from:
      - {topic: ATT, field: Pitch, scale: 0.017453292519943295}
  psi:
    unit: rad
    from:
      - {topic: ATT, field: Yaw, scale: 0.017453292519943295}
  p:
    unit: rad/s
    from:
      - {topic: IMU, field: GyrX}
      - {topic: RATE, field: R, scale: 0.017453292519943295}
  q:
    unit: rad/s
    from:
      - {topic: IMU, field: GyrY}
      - {topic: RATE, field: P, scale: 0.017453292519943295}
  r:
    unit: rad/s
    from:
      - {topic: IMU, field: GyrZ}
      - {topic: RATE, field: Y, scale: 0.017453292519943295}
  acc_x:
    unit: m/s^2
    from:
      - {topic: IMU, field: AccX}
  acc_y:
    unit: m/s^2
    from:
      - {topic: IMU, field: AccY}
  acc_z:
    unit: m/s^2
    from:
      - {topic: IMU, field: AccZ}
  height:
    unit: m
    description: altitude above home (CTUN.Alt)
    from:
      - {topic: CTUN, field: Alt}
      - {topic: BARO, field: Alt}
  ref_height:
    unit: m
    from:
      - {topic: CTUN, field: DAlt}
  ref_phi:
    unit: rad
    from:
      - {topic: ATT, field: DesRoll, scale: 0.017453292519943295}
  ref_theta:
    unit: rad
    from:
      - {topic: ATT, field: DesPitch, scale: 0.017453292519943295}
  ref_psi:
    unit: rad
    from:
      - {topic: ATT, field: DesYaw, scale: 0.017453292519943295}
  ref_p:
    unit: rad/s
    from:
      - {topic: RATE, field: RDes, scale: 0.017453292519943295}
  ref_q:
    unit: rad/s
    from:
      - {topic: RATE, field: PDes, scale: 0.017453292519943295}
  ref_r:
    unit: rad/s
    from:
      - {topic: RATE, field: YDes, scale: 0.017453292519943295}
  tau_x_cmd:
    unit: "1"
    from:
      - {topic: RATE, field: ROut}
  tau_y_cmd:
    unit: "1"
    from:
      - {topic: RATE, field: POut}
  tau_z_cmd:
    unit: "1"
    from:
      - {topic: RATE, field: YOut}
  f_t_cmd:
    unit: "1"
    from:
      - {topic: CTUN, field: ThO}
  m1_cmd:
    unit: "1"
    from:
      - {topic: RCOU, field: C1, scale: 0.001, offset: -1.0}
  m2_cmd:
    unit: "1"
    from:
      - {topic: RCOU, field: C2, scale: 0.001, offset: -1.0}
  m3_cmd:
    unit: "1"
    from:
      - {topic: RCOU, field: C3, scale: 0.001, offset: -1.0}
  m4_cmd:
    unit: "1"
    from:
      - {topic: RCOU, field: C4, scale: 0.001, offset: -1.0}
  battery_v:
    unit: V
    from:
      - {topic: BAT, field: Volt}
