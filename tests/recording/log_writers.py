"""Small writers of foreign log formats for the import tests (nothing is downloaded).

* :func:`write_ulog_spec`: ULog bytes per PX4's published "ULog File Format" (header, flag bits,
  formats with a nested type, info, parameters, subscriptions with a multi-instance topic, data,
  a logged message, a dropout).  The tests read it with pyulog and write it again with pyulog's
  own writer (``ULog.write_ulog``), and import that.
* :func:`write_dataflash`: ArduPilot DataFlash bytes (``A3 95`` head, FMT records first, then
  FMTU/UNIT/MULT and the messages), read back by pymavlink's DFReader.
* :func:`write_ros2_bag`: a ROS 2 bag written with rosbags' own writer.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np

RATE_HZ = 100
DURATION_S = 3.0


def flight(n: int = int(RATE_HZ * DURATION_S)):
    """A made-up flight: attitude (ZYX Euler) and its commands, one row per 10 ms."""
    t = np.arange(n) / RATE_HZ
    phi = 0.2 * np.sin(2 * np.pi * 0.5 * t)
    theta = -0.1 * np.sin(2 * np.pi * 0.3 * t + 0.4)
    psi = 0.5 + 0.3 * t / DURATION_S
    return t, phi, theta, psi


def quaternion(phi, theta, psi):
    """w, x, y, z of ZYX Euler angles (body to earth)."""
    cr, sr, cp, sp = math.cos(phi / 2), math.sin(phi / 2), math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


# -- ULog ------------------------------------------------------------------------------------------
def _msg(kind: bytes, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), kind[0]) + body


def _kv(kind: bytes, key: str, value: bytes) -> bytes:
    k = key.encode()
    return _msg(kind, struct.pack("<B", len(k)) + k + value)


T0_US = 5_000_000  # the logger starts 5 s after boot


def write_ulog_spec(path: Path, *, cut_data_at: int | None = None) -> Path:
    """A ULog per the spec; ``cut_data_at`` stops after that many data rows (then cut mid-record)."""
    t, phi, theta, psi = flight()
    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", T0_US))
    out += _msg(b"B", bytes(16) + bytes(24))
    formats = {
        "vehicle_attitude": "uint64_t timestamp;float[4] q;",
        "vehicle_angular_velocity": "uint64_t timestamp;float[3] xyz;",
        "vehicle_torque_setpoint": "uint64_t timestamp;float[3] xyz;",
        "vehicle_thrust_setpoint": "uint64_t timestamp;float[3] xyz;",
        "actuator_motors": "uint64_t timestamp;float[4] control;",
        "battery_status": "uint64_t timestamp;float voltage_v;uint8_t cell_count;",
        "sensor_accel": "uint64_t timestamp;uint32_t device_id;float x;float y;float z;",
        "esc_report": "int32_t esc_rpm;float esc_voltage;",
        "esc_status": "uint64_t timestamp;uint8_t esc_count;esc_report[2] esc;",
    }
    for name, fmt in formats.items():
        out += _msg(b"F", f"{name}:{fmt}".encode())
    out += _kv(b"I", "char[9] sys_name", b"PX4_SITL\x00"[:9])
    out += _kv(b"I", "char[4] ver_hw", b"SITL")
    out += _kv(b"P", "float MC_ROLLRATE_P", struct.pack("<f", 0.15))
    out += _kv(b"P", "int32_t SYS_AUTOSTART", struct.pack("<i", 4001))
    subs = [("vehicle_attitude", 0), ("vehicle_angular_velocity", 0), ("vehicle_torque_setpoint", 0),
            ("vehicle_thrust_setpoint", 0), ("actuator_motors", 0), ("battery_status", 0),
            ("sensor_accel", 0), ("sensor_accel", 1), ("esc_status", 0)]
    for i, (name, multi) in enumerate(subs):
        out += _msg(b"A", struct.pack("<BH", multi, i) + name.encode())
    rows = 0
    for k in range(len(t)):
        ts = T0_US + int(round(t[k] * 1e6))
        q = quaternion(phi[k], theta[k], psi[k])
        p = 0.2 * 2 * np.pi * 0.5 * math.cos(2 * np.pi * 0.5 * t[k])
        data = [
            struct.pack("<Q4f", ts, *q),
            struct.pack("<Q3f", ts, p, 0.01 * k, -0.02),
            struct.pack("<Q3f", ts, 0.05 * math.sin(k / 7), -0.01, 0.002),
            struct.pack("<Q3f", ts, 0.0, 0.0, -0.48),
            struct.pack("<Q4f", ts, 0.40, 0.41, 0.42, 0.43 + 0.001 * k),
            struct.pack("<QfB", ts, 16.8 - 0.01 * k, 4),
            struct.pack("<QI3f", ts, 101, 0.1, -0.2, -9.81),
            struct.pack("<QI3f", ts + 500, 202, 0.11, -0.21, -9.8),
            struct.pack("<QBifif", ts, 2, 5000 + k, 16.7, 5100 + k, 16.6),
        ]
        for i, d in enumerate(data):
            if k % 10 and subs[i][0] in ("battery_status", "esc_status"):
                continue  # 10 Hz topics
            out += _msg(b"D", struct.pack("<H", i) + d)
        if k == 50:
            out += _msg(b"L", struct.pack("<BQ", ord("4"), ts) + b"Low battery warning test")
            out += _msg(b"O", struct.pack("<H", 30))
        rows += 1
        if cut_data_at is not None and rows >= cut_data_at:
            out += _msg(b"D", struct.pack("<H", 0) + struct.pack("<Q4f", ts + 10_000, *q))[:-7]
            break
    path.write_bytes(bytes(out))
    return path


# -- DataFlash -------------------------------------------------------------------------------------
FMT_TYPE = 128


def _df(msg_type: int, payload: bytes) -> bytes:
    return bytes([0xA3, 0x95, msg_type]) + payload


def _fmt(type_id: int, name: str, fmt: str, columns: str) -> bytes:
    size = 3 + struct.calcsize("<" + "".join(_DF_STRUCT[c] for c in fmt))
    return _df(FMT_TYPE, struct.pack("<BB4s16s64s", type_id, size, name.encode(), fmt.encode(),
                                     columns.encode()))


_DF_STRUCT = {"Q": "Q", "B": "B", "b": "b", "H": "H", "f": "f", "d": "d", "N": "16s", "Z": "64s",
              "n": "4s", "i": "i", "I": "I"}

#: type id -> (name, format, columns, unit ids, multiplier ids)
DF_TYPES = {
    129: ("UNIT", "QbZ", "TimeUS,Id,Label", None, None),
    130: ("MULT", "Qbd", "TimeUS,Id,Mult", None, None),
    131: ("FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds", None, None),
    132: ("ATT", "Qffffff", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw", "sdddddd", "F000000"),
    133: ("IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ", "s#EEEooo", "F-000000"),
    134: ("RATE", "Qffffff", "TimeUS,RDes,R,ROut,PDes,P,POut", "skk-kk-", "F00-00-"),
    135: ("RCOU", "QHHHH", "TimeUS,C1,C2,C3,C4", "sYYYY", "F0000"),
    136: ("BAT", "Qf", "TimeUS,Volt", "sv", "F0"),
    137: ("PARM", "QNf", "TimeUS,Name,Value", None, None),
    138: ("MSG", "QZ", "TimeUS,Message", None, None),
}
UNITS = {"s": "s", "d": "deg", "k": "deg/s", "E": "rad/s", "o": "m/s/s", "Y": "us", "v": "V", "-": "",
         "#": "instance"}
MULTS = {"F": 1e-6, "0": 1.0, "-": 0.0}


def write_dataflash(path: Path, *, cut: int | None = None) -> Path:
    """A DataFlash log: FMT records, units, then 3 s of ATT/IMU (2 instances)/RATE/RCOU/BAT at 100 Hz."""
    t, phi, theta, psi = flight()
    out = bytearray(_df(FMT_TYPE, struct.pack("<BB4s16s64s", FMT_TYPE, 89, b"FMT", b"BBnNZ",
                                              b"Type,Length,Name,Format,Columns")))
    for tid, (name, fmt, cols, _, _) in DF_TYPES.items():
        out += _fmt(tid, name, fmt, cols)
    for uid, label in UNITS.items():
        out += _df(129, struct.pack("<Qb64s", 0, ord(uid), label.encode()))
    for mid, mult in MULTS.items():
        out += _df(130, struct.pack("<Qbd", 0, ord(mid), mult))
    for tid, (_, _, _, units, mults) in DF_TYPES.items():
        if units:
            out += _df(131, struct.pack("<QB16s16s", 0, tid, units.encode(), mults.encode()))
    out += _df(137, struct.pack("<Q16sf", 1000, b"ATC_RAT_RLL_P", 0.135))
    out += _df(137, struct.pack("<Q16sf", 1000, b"MOT_SPIN_MIN", 0.15))
    for k in range(len(t)):
        us = 2_000_000 + int(round(t[k] * 1e6))
        d = np.degrees
        out += _df(132, struct.pack("<Q6f", us, d(phi[k]) + 1, d(phi[k]), d(theta[k]), d(theta[k]),
                                    d(psi[k]), d(psi[k])))
        for inst in (0, 1):
            out += _df(133, struct.pack("<QB6f", us + inst * 100, inst, 0.1 * inst + math.sin(k / 9),
                                        0.02, -0.03, 0.1, 0.2, -9.81))
        out += _df(134, struct.pack("<Q6f", us, 10.0, 9.5, 0.05 * math.sin(k / 5), -3.0, -2.5, 0.01))
        out += _df(135, struct.pack("<Q4H", us, 1400 + k % 7, 1410, 1420, 1430))
        if k % 10 == 0:
            out += _df(136, struct.pack("<Qf", us, 16.8 - 0.001 * k))
        if k == 120:
            out += _df(138, struct.pack("<Q64s", us, b"Mission: 1 WP"))
    data = bytes(out)
    path.write_bytes(data if cut is None else data[:cut])
    return path


# -- ROS 2 -----------------------------------------------------------------------------------------
def write_ros2_bag(folder: Path, orientations) -> Path:
    """A ROS 2 bag (sqlite3) with ``sensor_msgs/msg/Imu`` on /imu/data and a String on /status.

    ``orientations``: list of (w, x, y, z) ENU/FLU quaternions, one IMU message each at 100 Hz.
    """
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    Imu, Header, Time = ts.types["sensor_msgs/msg/Imu"], ts.types["std_msgs/msg/Header"], \
        ts.types["builtin_interfaces/msg/Time"]
    Quat, Vec = ts.types["geometry_msgs/msg/Quaternion"], ts.types["geometry_msgs/msg/Vector3"]
    String = ts.types["std_msgs/msg/String"]
    with Writer(folder, version=9) as w:
        imu = w.add_connection("/imu/data", Imu.__msgtype__, typestore=ts)
        status = w.add_connection("/status", String.__msgtype__, typestore=ts)
        for k, (qw, qx, qy, qz) in enumerate(orientations):
            stamp = 1_700_000_000_000_000_000 + k * 10_000_000
            head = Header(stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id="base_link")
            msg = Imu(header=head,
                      orientation=Quat(x=qx, y=qy, z=qz, w=qw),
                      orientation_covariance=np.arange(9, dtype=np.float64) * 0.01,
                      angular_velocity=Vec(x=0.1 * k, y=-0.2, z=0.3),
                      angular_velocity_covariance=np.zeros(9), linear_acceleration=Vec(x=0.0, y=0.0, z=9.81),
                      linear_acceleration_covariance=np.zeros(9))
            w.write(imu, stamp, ts.serialize_cdr(msg, Imu.__msgtype__))
            if k % 50 == 0:
                w.write(status, stamp, ts.serialize_cdr(String(data=f"step {k}"), String.__msgtype__))
    return folder
