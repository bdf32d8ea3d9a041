"""`bench log import`: PX4 ULog, ArduPilot DataFlash and ROS 2 bags, written by their own libraries.

Every field of every source message comes back from the MCAP (compared with what pyulog, pymavlink
and rosbags read from the source), the shipped mappings give the vehicle record's signals with the
frame conversions, and bad or truncated files are one line, exit 2, with what was readable kept.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Log_pb2 import Log as FoxgloveLog
from log_writers import (
    DF_TYPES,
    T0_US,
    flight,
    quaternion,
    write_dataflash,
    write_ros2_bag,
    write_ulog_spec,
)
from mcap.reader import make_reader

from bench.cli import main
from bench.errors import DataError
from bench.recording.imports import import_log
from bench.recording.paths import flatten
from bench.recording.reader import Log
from bench.signals import load_signals


def _cli(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def _messages(path, topic):
    """Decoded JSON messages of ``topic``, by the mcap library (not bench's reader)."""
    with open(path, "rb") as fh:
        return [(m.log_time, json.loads(m.data)) for _, _, m in make_reader(fh).iter_messages(topics=[topic])]


@pytest.fixture(scope="module")
def ulog_file(tmp_path_factory):
    """A ULog written by pyulog's own writer (from one written per the spec and read by pyulog)."""
    from pyulog import ULog

    d = tmp_path_factory.mktemp("ulog")
    spec = write_ulog_spec(d / "spec.ulg")
    ULog(str(spec)).write_ulog(str(d / "flight.ulg"))
    return d / "flight.ulg"


def test_ulog_every_topic_and_field_round_trips(ulog_file, tmp_path, capsys):
    from pyulog import ULog

    out = tmp_path / "flight.mcap"
    code, _, err = _cli(["log", "import", ulog_file, "-o", out], capsys)
    assert code == 0 and len(err.strip().splitlines()) == 1 and err.startswith(f"wrote {out} from ulog")
    ulog = ULog(str(ulog_file))
    for d in ulog.data_list:
        multi = sum(x.name == d.name for x in ulog.data_list) > 1
        topic = f"/px4/{d.name}" + (f"/{d.multi_id}" if multi else "")
        msgs = _messages(out, topic)
        assert len(msgs) == len(d.data["timestamp"]), topic
        for f in d.field_data:
            got = np.array([flatten(m)[f.field_name] for _, m in msgs])
            assert np.array_equal(got, d.data[f.field_name].astype(got.dtype)), (topic, f.field_name)
        # log time: since the logger started
        assert [lt for lt, _ in msgs] == [(int(ts) - T0_US) * 1000 for ts in d.data["timestamp"]]
    assert {f"/px4/sensor_accel/{i}" for i in (0, 1)} <= set(Log(out).channels)
    # nested types as objects: esc[1].esc_rpm, arrays as lists
    first = _messages(out, "/px4/esc_status")[0][1]
    assert first["esc"][1]["esc_rpm"] == 5100 and len(_messages(out, "/px4/vehicle_attitude")[0][1]["q"]) == 4
    log = Log(out)
    md = log.metadata
    # one metadata entry per parameter (Foxglove shows them as key = value), values as JSON text
    assert {k: json.loads(v) for k, v in md["parameters"].items()} == \
        {"MC_ROLLRATE_P": pytest.approx(0.15), "SYS_AUTOSTART": 4001}
    assert md["ulog_info"]["ver_hw"] == "SITL"
    assert md["log_messages"]["list"] == [{"t_s": 0.5, "level": "warning",
                                           "text": "Low battery warning test"}]
    assert md["dropouts"]["list"] == [{"t_s": pytest.approx(0.5005), "duration_s": 0.03}]
    # a signal name with a nested path is accepted where signals are named
    t, rpm = log.series("/px4/esc_status:esc[1].esc_rpm")
    assert rpm[:2].tolist() == [5100, 5110]


def test_px4_mapping_gives_the_vehicle_record(ulog_file, tmp_path):
    out = tmp_path / "flight.mcap"
    r = import_log(ulog_file, out)
    wanted = {"phi", "theta", "psi", "p", "tau_x_cmd", "f_t_cmd", "m1_cmd", "battery_v"}
    assert wanted <= set(r.vehicle_signals)
    sig = load_signals(out, None)  # no names: the whole vehicle record, by bare names
    t, phi = sig["phi"]
    tt, ph, th, ps = flight()
    assert np.allclose(np.diff(t), 0.01) and len(t) == len(tt)
    # quaternion (float32 in the log) -> ZYX Euler: the angles the flight was made of
    assert np.allclose(phi, ph, atol=2e-6) and np.allclose(sig.values("theta"), th, atol=2e-6)
    assert np.allclose(sig.values("psi"), ps, atol=2e-6)
    assert np.allclose(sig.values("f_t_cmd"), 0.48)  # thrust is -z in FRD
    # the 10 Hz battery is held between its samples (zero-order hold), never interpolated
    v = sig.values("battery_v")
    assert np.all(v[:10] == v[0]) and v[10] < v[0]
    units = Log(out).units_of("/vehicle")
    assert units["phi"] == "rad" and units["p"] == "rad/s" and units["tau_x_cmd"] == "1"


def test_vehicle_pose_is_a_valid_foxglove_frame_transform(ulog_file, tmp_path):
    out = tmp_path / "flight.mcap"
    import_log(ulog_file, out)
    with out.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        tf = [(s, m) for s, c, m in reader.iter_messages(topics=["/tf"])]
    schema = tf[0][0]
    assert schema.name == "foxglove.FrameTransform" and schema.encoding == "protobuf"
    decoded = []
    for _, m in tf:
        ft = FrameTransform()
        ft.ParseFromString(m.data)  # Foxglove's published protobuf definition
        decoded.append(ft)
    assert (decoded[0].parent_frame_id, decoded[0].child_frame_id) == ("world", "ned")
    body = decoded[1:]
    assert all((d.parent_frame_id, d.child_frame_id) == ("ned", "base_link") for d in body)
    assert 140 <= len(body) <= 151  # 3 s at <= 50 Hz
    t, ph, th, ps = flight()
    for d in body[::20]:
        k = round((d.timestamp.seconds + d.timestamp.nanos / 1e9) * 100)
        w, x, y, z = quaternion(ph[k], th[k], ps[k])
        got = (d.rotation.w, d.rotation.x, d.rotation.y, d.rotation.z)
        assert abs(abs(np.dot(got, (w, x, y, z))) - 1) < 1e-6
    log_schema = next(s for s in summary.schemas.values() if s.name == "foxglove.Log")
    chan = next(c for c in summary.channels.values() if c.schema_id == log_schema.id)
    with out.open("rb") as fh:
        (msg,) = [m for _, _, m in make_reader(fh).iter_messages(topics=[chan.topic])]
    entry = FoxgloveLog()
    entry.ParseFromString(msg.data)
    assert entry.message == "Low battery warning test" and entry.level == FoxgloveLog.WARNING


def test_truncated_ulog_keeps_what_was_readable(tmp_path, capsys):
    cut = write_ulog_spec(tmp_path / "cut.ulg", cut_data_at=120)
    out = tmp_path / "cut.mcap"
    code, stdout, err = _cli(["log", "import", cut, "-o", out], capsys)
    assert code == 2 and stdout == "" and len(err.strip().splitlines()) == 1
    assert "truncated or corrupt" in err and f"wrote {out}" in err and "Traceback" not in err
    t, _ = load_signals(out, ["/px4/vehicle_attitude:q[0]"])["/px4/vehicle_attitude:q[0]"]
    assert len(t) == 120


@pytest.mark.parametrize("content, expected", [
    (b"", "empty file (0 bytes)"),
    (b"\x00\x01\x02garbage" * 20, "not a log bench imports: it starts with 00 01 02"),
    (b"ULog\x01\x12\x35\x01" + b"\xff" * 40, "ULog"),
    (b"\xa3\x95\x80" + b"\x07" * 50, "DataFlash"),
])
def test_bad_files_are_one_line(tmp_path, capsys, content, expected):
    bad = tmp_path / "bad.bin"
    bad.write_bytes(content)
    code, out, err = _cli(["log", "import", bad, "-o", tmp_path / "x.mcap"], capsys)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert expected in err and str(bad) in err and "Traceback" not in err


def test_dataflash_every_message_round_trips_with_units(tmp_path):
    from pymavlink import DFReader

    src = write_dataflash(tmp_path / "flight.bin")
    out = tmp_path / "flight.mcap"
    r = import_log(src, out)
    reader = DFReader.DFReader_binary(str(src), zero_time_base=True)
    seen: dict[str, list] = {}
    while (m := reader.recv_msg()) is not None:
        if m.get_type() in ("FMT", "FMTU", "UNIT", "MULT"):
            continue
        topic = f"/ardupilot/{m.get_type()}" + (f"/{m.I}" if m.get_type() == "IMU" else "")
        seen.setdefault(topic, []).append({f: getattr(m, f) for f in m.get_fieldnames()})
    log = Log(out)
    for topic, rows in seen.items():
        got = [msg for _, msg in _messages(out, topic)]
        assert got == rows, topic
    assert log.units_of("/ardupilot/IMU/0")["GyrX"] == "rad/s"
    assert log.units_of("/ardupilot/ATT")["Roll"] == "deg"
    assert json.loads(log.metadata["parameters"]["ATC_RAT_RLL_P"]) == pytest.approx(0.135)
    assert log.metadata["log_messages"]["list"][0]["text"] == "Mission: 1 WP"
    # the ArduPilot mapping: degrees to rad, PWM to [0, 1], instance 0 of the IMU
    sig = load_signals(out, ["phi", "ref_phi", "p", "m1_cmd", "tau_x_cmd"])
    t, ph, _, _ = flight()
    assert np.allclose(sig.values("phi"), ph, atol=1e-6)
    assert np.allclose(sig.values("ref_phi") - sig.values("phi"), math.radians(1), atol=1e-6)
    assert np.allclose(sig.values("p")[:3], [math.sin(k / 9) for k in range(3)], atol=1e-6)
    assert np.allclose(sig.values("m1_cmd")[:8], [0.4, 0.401, 0.402, 0.403, 0.404, 0.405, 0.406, 0.4])
    assert {"tau_z_cmd", "f_t_cmd"} <= set(r.vehicle_missing)
    assert sorted(DF_TYPES[t][0] for t in DF_TYPES if DF_TYPES[t][3]) == ["ATT", "BAT", "IMU", "RATE", "RCOU"]


def test_truncated_dataflash_keeps_what_was_readable(tmp_path, capsys):
    whole = write_dataflash(tmp_path / "whole.bin")
    size = whole.stat().st_size
    cut = write_dataflash(tmp_path / "cut.bin", cut=size // 2 + 5)
    out = tmp_path / "cut.mcap"
    code, _, err = _cli(["log", "import", cut, "-o", out], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "truncated" in err
    n = len(_messages(out, "/ardupilot/ATT"))
    assert 100 < n < 300


def _euler_ned_to_enu_quaternion(phi, theta, psi):
    """The ENU/FLU orientation (w, x, y, z) of a body at ZYX Euler (phi, theta, psi) in NED/FRD."""
    from scipy.spatial.transform import Rotation

    R_ned = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
    T = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    F = np.diag([1.0, -1.0, -1.0])
    x, y, z, w = Rotation.from_matrix(T @ R_ned @ F).as_quat()
    return w, x, y, z


def test_ros2_bag_every_field_and_an_enu_mapping(tmp_path):
    from rosbags.highlevel import AnyReader

    t, ph, th, ps = flight(200)
    quats = [_euler_ned_to_enu_quaternion(a, b, c) for a, b, c in zip(ph, th, ps)]
    # a body facing north, level (NED Euler 0, 0, 0) faces +y in ENU: a +90 deg yaw there
    w, x, y, z = _euler_ned_to_enu_quaternion(0.0, 0.0, 0.0)
    assert np.allclose([w, x, y, z], [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    bag = write_ros2_bag(tmp_path / "bag", quats)
    mapping = tmp_path / "imu_mapping.yaml"
    mapping.write_text(
        "source: ros2\nclock: [imu/data]\nsignals:\n"
        + "".join(f"  {n}:\n    unit: rad\n    from:\n      - {{topic: imu/data, quaternion: "
                  f"[orientation.w, orientation.x, orientation.y, orientation.z], angle: {a}, "
                  f"frame: enu_flu}}\n" for n, a in (("phi", "roll"), ("theta", "pitch"), ("psi", "yaw")))
        + "  q:\n    unit: rad/s\n    from:\n"
        + "      - {topic: imu/data, field: angular_velocity.y, scale: -1.0}\n")
    out = tmp_path / "bag.mcap"
    import_log(bag, out, mapping=str(mapping))
    with AnyReader([bag]) as reader:
        for conn, stamp, raw in reader.messages():
            pass
    got = _messages(out, "/ros2/imu/data")
    assert len(got) == 200
    m = got[7][1]
    assert m["orientation_covariance"] == pytest.approx((np.arange(9) * 0.01).tolist())
    assert m["header"]["frame_id"] == "base_link" and m["angular_velocity"]["x"] == pytest.approx(0.7)
    status = [x["data"] for _, x in _messages(out, "/ros2/status")]
    assert status == ["step 0", "step 50", "step 100", "step 150"]
    sig = load_signals(out, ["phi", "theta", "psi", "q"])
    assert np.allclose(sig.values("phi"), ph) and np.allclose(sig.values("theta"), th)
    assert np.allclose(sig.values("psi"), ps) and np.allclose(sig.values("q"), 0.2)
    assert Log(out).channels["/ros2/imu/data"].metadata["ros_type"] == "sensor_msgs/msg/Imu"


def test_unknown_mapping_and_bad_mapping_are_one_line(ulog_file, tmp_path, capsys):
    code, _, err = _cli(["log", "import", ulog_file, "-o", tmp_path / "x.mcap", "--mapping", "nope"], capsys)
    assert code == 2 and "no such mapping file; shipped mappings: ardupilot, px4" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("source: px4\nclock: [vehicle_attitude]\nsignals:\n  phi:\n    from:\n"
                   "      - {topic: vehicle_attitude, field: x, quaternion: [a, b, c, d], angle: roll}\n")
    code, _, err = _cli(["log", "import", ulog_file, "-o", tmp_path / "x.mcap", "--mapping", bad], capsys)
    assert code == 2 and str(bad) in err and "exactly one of field" in err and "Traceback" not in err


def test_the_mapping_vocabulary_is_the_vehicle_records(ulog_file):
    """The shipped mappings name the vehicle record's signals (VEHICLE contract's column names)."""
    from bench.recording.imports.mapping import load_mapping

    record = {"f_t_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd", "m1_cmd", "m2_cmd", "m3_cmd", "m4_cmd",
              "phi", "theta", "psi", "p", "q", "r", "acc_x", "acc_y", "acc_z", "height",
              "ref_phi", "ref_theta", "ref_psi", "ref_height"}
    for name in ("px4", "ardupilot"):
        m = load_mapping(name)
        assert record <= set(m.signals), name
        with pytest.raises(DataError):
            load_signals(ulog_file, ["phi"])  # a ULog itself is not a record: import it first
