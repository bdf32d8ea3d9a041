# PX4 ULog -> bench's vehicle signals (bench log import FILE.ulg -o OUT.mcap).
# PX4 uses bench's frames already: earth north-east-down, body front-right-down (FRD), quaternions
# w, x, y, z rotating body to earth (Hamilton). Candidates are tried in order: the first whose
# topic and fields are in the log is used (uORB topics of PX4 v1.13+ first, then older ones).
# Normalised commands are PX4's: torque setpoints in [-1, 1], thrust in [0, 1] (upward thrust is
# -z in FRD, hence scale -1), motor outputs in [0, 1] in PX4's motor order (quad X: 1 front right,
# 2 rear left, 3 front left, 4 rear right; bench's params.yaml is a "+" frame: give your vehicle's
# geometry before a vehicle-level diagnosis).
source: px4
description: PX4 uORB topics as logged by the PX4 logger
clock: [vehicle_angular_velocity, sensor_combined, vehicle_attitude]
signals:
  phi:
    unit: rad
    from:
      - {topic: vehicle_attitude, quaternion: ["q[0]", "q[1]", "q[2]", "q[3]"], angle: roll}
  theta:
    unit: rad
    from:
      - {topic: vehicle_attitude, quaternion: ["q[0]", "q[1]", "q[2]", "q[3]"], angle: pitch}
  psi:
    unit: rad
    from:
      - {topic: vehicle_attitude, quaternion: ["q[0]", "q[1]", "q[2]", "q[3]"], angle: yaw}
  p:
    unit: rad/s
    from:
      - {topic: vehicle_angular_velocity, field: "xyz[0]"}
      - {topic: sensor_combined, field: "gyro_rad[0]"}
  q:
    unit: rad/s
    from:
      - {topic: vehicle_angular_velocity, field: "xyz[1]"}
      - {topic: sensor_combined, field: "gyro_rad[1]"}
  r:
    unit: rad/s
    from:
      - {topic: vehicle_angular_velocity, field: "xyz[2]"}
      - {topic: sensor_combined, field: "gyro_rad[2]"}
  acc_x:
    unit: m/s^2
    from:
      - {topic: sensor_combined, field: "accelerometer_m_s2[0]"}
  acc_y:
    unit: m/s^2
    from:
      - {topic: sensor_combined, field: "accelerometer_m_s2[1]"}
  acc_z:
    unit: m/s^2
    from:
      - {topic: sensor_combined, field: "accelerometer_m_s2[2]"}
  x:
    unit: m
    description: north position (local NED frame)
    from:
      - {topic: vehicle_local_position, field: x}
  y:
    unit: m
    description: east position
    from:
      - {topic: vehicle_local_position, field: y}
  height:
    unit: m
    description: height above the local origin (-z)
    from:
      - {topic: vehicle_local_position, field: z, scale: -1.0}
  ref_phi:
    unit: rad
    from:
      - {topic: vehicle_attitude_setpoint, quaternion: ["q_d[0]", "q_d[1]", "q_d[2]", "q_d[3]"], angle: roll}
      - {topic: vehicle_attitude_setpoint, field: roll_body}
  ref_theta:
    unit: rad
    from:
      - {topic: vehicle_attitude_setpoint, quaternion: ["q_d[0]", "q_d[1]", "q_d[2]", "q_d[3]"], angle: pitch}
      - {topic: vehicle_attitude_setpoint, field: pitch_body}
  ref_psi:
    unit: rad
    from:
      - {topic: vehicle_attitude_setpoint, quaternion: ["q_d[0]", "q_d[1]", "q_d[2]", "q_d[3]"], angle: yaw}
      - {topic: vehicle_attitude_setpoint, field: yaw_body}
  ref_p:
    unit: rad/s
    from:
      - {topic: vehicle_rates_setpoint, field: roll}
  ref_q:
    unit: rad/s
    from:
      - {topic: vehicle_rates_setpoint, field: pitch}
  ref_r:
    unit: rad/s
    from:
      - {topic: vehicle_rates_setpoint, field: yaw}
  ref_height:
    unit: m
    from:
      - {topic: vehicle_local_position_setpoint, field: z, scale: -1.0}
      - {topic: trajectory_setpoint, field: "position[2]", scale: -1.0}
  tau_x_cmd:
    unit: "1"
    description: normalised roll torque setpoint
    from:
      - {topic: vehicle_torque_setpoint, field: "xyz[0]"}
      - {topic: actuator_controls_0, field: "control[0]"}
  tau_y_cmd:
    unit: "1"
    from:
      - {topic: vehicle_torque_setpoint, field: "xyz[1]"}
      - {topic: actuator_controls_0, field: "control[1]"}
  tau_z_cmd:
    unit: "1"
    from:
      - {topic: vehicle_torque_setpoint, field: "xyz[2]"}
      - {topic: actuator_controls_0, field: "control[2]"}
  f_t_cmd:
    unit: "1"
    description: normalised collective thrust setpoint (upward)
    from:
      - {topic: vehicle_thrust_setpoint, field: "xyz[2]", scale: -1.0}
      - {topic: actuator_controls_0, field: "control[3]"}
  m1_cmd:
    unit: "1"
    from:
      - {topic: actuator_motors, field: "control[0]"}
  m2_cmd:
    unit: "1"
    from:
      - {topic: actuator_motors, field: "control[1]"}
  m3_cmd:
    unit: "1"
    from:
      - {topic: actuator_motors, field: "control[2]"}
  m4_cmd:
    unit: "1"
    from:
      - {topic: actuator_motors, field: "control[3]"}
  battery_v:
    unit: V
    from:
      - {topic: battery_status, field: voltage_v}
      - {topic: battery_status, field: voltage_filtered_v}
