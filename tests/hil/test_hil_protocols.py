"""Golden frames and property tests for the HIL protocols (DroneCAN, slcan, BNO055, DBC)."""

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.hil import bno055 as B
from bench.hil.dbc_esc import DbcEscCodec
from bench.hil.dronecan_esc import DroneCanCodec, EscStatus, command_value
from bench.hil.slcan import SlcanFrame, SlcanParser, encode_frame


# -- DroneCAN ---------------------------------------------------------------------------------
def test_raw_command_golden_frame():
    codec = DroneCanCodec(node_id=10, priority=16)
    frames = codec.raw_command([1000, 2000, 4000, 8191], transfer_id=5)
    assert frames == [(0x1004060A, bytes.fromhex("e80f407a03ffdfc5"))]


def test_transfer_id_increments_per_type_and_wraps():
    codec = DroneCanCodec(node_id=10)
    tails = [codec.raw_command([0])[0][1][-1] & 0x1F for _ in range(34)]
    assert tails[:3] == [0, 1, 2] and tails[31] == 31 and tails[32] == 0
    # NodeStatus has its own counter
    assert codec.node_status(1)[0][1][-1] & 0x1F == 0


def test_command_value_scaling_and_clamp():
    assert command_value(1.0) == 8191 and command_value(0.5) == 4096
    assert command_value(2.0) == 8191 and command_value(-0.1) == 0 and command_value(math.nan) == 0


def test_status_round_trip_multi_frame():
    esc = DroneCanCodec(node_id=21)
    bench = DroneCanCodec(node_id=100)
    frames = esc.esc_status(esc_index=1, rpm=-1234, voltage_v=15.5, current_a=2.25, temperature_k=310)
    assert len(frames) == 3  # 14 bytes + CRC over 7-byte frame payloads
    got = [bench.feed(i, d, 7) for i, d in frames]
    assert got[:2] == [None, None]
    s = got[2]
    assert isinstance(s, EscStatus) and s.node_id == 21 and s.esc_index == 1 and s.rpm == -1234
    assert s.voltage_v == pytest.approx(15.5) and s.current_a == pytest.approx(2.25)


def test_status_with_corrupted_middle_frame_is_rejected_by_crc():
    esc, bench = DroneCanCodec(node_id=21), DroneCanCodec(node_id=100)
    frames = esc.esc_status(esc_index=1, rpm=100)
    i, d = frames[1]
    bad = bytes([d[0] ^ 0xFF]) + d[1:]
    assert [bench.feed(*f) for f in (frames[0], (i, bad), frames[2])][-1] is None
    assert bench.errors == 1


can_frame = st.tuples(st.integers(0, 0x1FFFFFFF), st.binary(min_size=0, max_size=8))


@settings(max_examples=200, deadline=None)
@given(garbage=st.lists(can_frame, max_size=30), rpm=st.integers(-(2 ** 17), 2 ** 17 - 1),
       index=st.integers(0, 31))
def test_dronecan_decoder_survives_garbage_and_finds_next_status(garbage, rpm, index):
    bench = DroneCanCodec(node_id=100)
    for can_id, data in garbage:
        bench.feed(can_id, data)  # must not raise
    frames = DroneCanCodec(node_id=33).esc_status(esc_index=index, rpm=rpm)
    out = [bench.feed(i, d) for i, d in frames]
    assert isinstance(out[-1], EscStatus) and out[-1].rpm == rpm and out[-1].esc_index == index


# -- slcan (Lawicel) --------------------------------------------------------------------------
def test_slcan_encode_and_parse():
    line = encode_frame(0x1004060A, bytes.fromhex("e80f407a03ffdfc5"))
    assert line == b"T1004060A8E80F407A03FFDFC5\r"
    p = SlcanParser()
    frame = SlcanFrame(0x1004060A, bytes.fromhex("e80f407a03ffdfc5"), True)
    assert p.feed(b"S8\rO\r" + line) == ["S8", "O", frame]
    assert p.errors == 0


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300), st.lists(st.integers(1, 50), max_size=10))
def test_slcan_parser_never_raises(data, cuts):
    p = SlcanParser()
    pos = 0
    for c in cuts + [len(data)]:
        for item in p.feed(data[pos:pos + c]):
            assert isinstance(item, (SlcanFrame, str))
        pos += c
    assert p.errors >= 0


@settings(max_examples=300, deadline=None)
@given(garbage=st.binary(max_size=200), can_id=st.integers(0, 0x1FFFFFFF), data=st.binary(max_size=8),
       chunk=st.integers(1, 40))
def test_slcan_frame_after_garbage_is_found(garbage, can_id, data, chunk):
    stream = garbage + encode_frame(can_id, data)
    p = SlcanParser()
    items = []
    for i in range(0, len(stream), chunk):
        items += p.feed(stream[i:i + chunk])
    assert items and items[-1] == SlcanFrame(can_id, data, True)


# -- BNO055 -----------------------------------------------------------------------------------
def test_bno055_frames_per_datasheet():
    assert B.encode_read(B.EUL_DATA, 6) == bytes.fromhex("aa011a06")
    assert B.encode_write(B.OPR_MODE, b"\x0c") == bytes.fromhex("aa003d010c")
    p = B.ResponseParser(expected_len=2)
    assert p.feed(bytes.fromhex("bb02a000")) == [B.Response(data=b"\xa0\x00")]
    # a good write is acknowledged with EE 01: a status response, not an error
    p.reset(None)
    got = p.feed(bytes.fromhex("ee01ee07"))
    assert [r.status for r in got] == [B.WRITE_SUCCESS, B.BUS_OVERRUN] and got[0].ok_write
    assert p.errors == 0


def test_bno055_datasheet_scaling_default_units():
    # default UNIT_SEL 0: gyro 16 LSB/dps, Euler 16 LSB/deg; accel 100 LSB per m/s^2
    # EUL registers in the order heading, roll, pitch: 30, 10, 20 deg
    raw = struct.pack("<12h", 981, 0, 0, 0, 0, 0, 16 * 90, 0, 0, 16 * 30, 16 * 10, 16 * 20)
    s = B.decode_burst(raw, B.ImuMapping(), unit_sel=0)
    assert s.acc[0] == pytest.approx(9.81)
    assert s.p == pytest.approx(math.radians(90))
    assert s.psi == pytest.approx(math.radians(30))
    # the BNO055's pitch turns about its x (body x): phi; its roll about its y (minus body y): -theta
    assert s.phi == pytest.approx(math.radians(20)) and s.theta == pytest.approx(math.radians(-10))


def test_mapping_heading_wraps_and_inverts():
    m = B.ImuMapping()
    assert m.euler_to_body(math.radians(350), 0, 0)[2] == pytest.approx(math.radians(-10))
    for phi, theta, psi in [(0.1, -0.2, 3.0), (-1.0, 0.5, -2.5)]:
        assert m.euler_to_body(*m.body_to_euler(phi, theta, psi)) == pytest.approx((phi, theta, psi))
    # at rest the chip (z up) reads +g on z; the body (z down) must read -g
    raw = struct.pack("<12h", 0, 0, 981, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert B.decode_burst(raw, m).acc[2] == pytest.approx(-9.81)


def test_mapping_rejects_non_rotation_and_bad_euler_picks():
    with pytest.raises(ValueError, match="rotation"):
        B.ImuMapping(axes=((1, 0, 0), (1, 0, 0), (0, 0, 1)))
    with pytest.raises(ValueError, match="determinant"):
        B.ImuMapping(axes=((1, 0, 0), (0, 1, 0), (0, 0, -1)))  # a mirror: a left-handed mounting
    with pytest.raises(ValueError, match="each of heading, roll, pitch once"):
        B.ImuMapping(euler=("roll", "roll", "heading"))
    with pytest.raises(ValueError, match="expected heading, roll or pitch"):
        B.ImuMapping(euler=("yaw", "pitch", "heading"))


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400), st.one_of(st.none(), st.integers(1, 128)), st.integers(1, 64))
def test_bno055_response_parser_never_raises(data, expected, chunk):
    p = B.ResponseParser(expected)
    for i in range(0, len(data), chunk):
        for r in p.feed(data[i:i + chunk]):
            assert (r.data is None) != (r.status is None)
            if r.data is not None:
                assert 1 <= len(r.data) <= 128
            else:
                assert r.status in B.STATUS_NAMES


@settings(max_examples=300, deadline=None)
@given(garbage=st.binary(max_size=120), payload=st.binary(min_size=24, max_size=24), chunk=st.integers(1, 30))
def test_bno055_response_found_after_garbage(garbage, payload, chunk):
    # no UART checksum: garbage that is itself a well-formed header+length/status cannot be told apart
    from hypothesis import assume

    assume(b"\xbb\x18" not in garbage and not any(
        garbage[i] == 0xEE and garbage[i + 1] in B.STATUS_NAMES for i in range(len(garbage) - 1)))
    stream = garbage + B.encode_data_response(payload)
    p = B.ResponseParser(expected_len=24)
    got = []
    for i in range(0, len(stream), chunk):
        got += p.feed(stream[i:i + chunk])
    assert got == [B.Response(data=payload)]
    assert (p.errors >= 1) if garbage else (p.errors == 0)


@settings(max_examples=300, deadline=None)
@given(garbage=st.binary(max_size=120), reg=st.integers(0, 0x7F), n=st.integers(1, 128))
def test_bno055_request_parser_resyncs(garbage, reg, n):
    p = B.RequestParser()
    p.feed(garbage)
    p.feed(b"\x00" * 140)  # line noise of zeros: a half request from the garbage is completed or dropped
    got = p.feed(B.encode_read(reg, n))
    assert got[-1] == B.Request(B.OP_READ, reg, n)


# -- DBC --------------------------------------------------------------------------------------
def test_dbc_codec_round_trip():
    c = DbcEscCodec()
    [(can_id, data)] = c.raw_command([1, 2, 8191, 0])
    assert can_id == 0x100 and data == bytes.fromhex("01000200ff1f0000")
    [(sid, sdata)] = c.esc_status(esc_index=3, rpm=-500, voltage_v=15.2)
    s = c.feed(sid, sdata, 9)
    assert s.esc_index == 3 and s.rpm == -500 and s.voltage_v == pytest.approx(15.2)
    assert c.feed(sid, b"\x01", 0) is None and c.errors == 1


def test_status_fast_path_checks_crc_and_decodes_every_nth():
    from bench.hil.dronecan_esc import EscHeartbeat

    esc, bench = DroneCanCodec(node_id=22), DroneCanCodec(node_id=100, decode_every=3)
    kinds = []
    for k in range(7):
        frames = esc.esc_status(esc_index=2, rpm=k)
        out = [bench.feed(i, d) for i, d in frames][-1]
        kinds.append(type(out).__name__)
        assert out.esc_index == 2 and out.node_id == 22
    # the first transfer of a node is always decoded (it maps the node to its ESC index)
    assert kinds == ["EscStatus", "EscHeartbeat", "EscHeartbeat", "EscStatus", "EscHeartbeat",
                     "EscHeartbeat", "EscStatus"]
    frames = esc.esc_status(esc_index=2, rpm=99)
    i, d = frames[1]
    assert [bench.feed(*f) for f in (frames[0], (i, bytes([d[0] ^ 1]) + d[1:]), frames[2])][-1] is None
    assert bench.errors == 1
    assert isinstance(EscHeartbeat(1, 2), EscHeartbeat)


def test_mapping_for_a_chip_turned_90_deg_swaps_the_tilts():
    # chip x points to the body's right, chip y to the body's front, chip z up
    m = B.ImuMapping(axes=((0, 1, 0), (1, 0, 0), (0, 0, -1)), euler=("roll", "pitch", "heading"))
    s = B.ImuSample(0.2, -0.1, 1.0, 0.3, -0.4, 0.5, (1.0, -2.0, -9.0))
    got = B.decode_burst(B.encode_burst(s, m), m)
    assert (got.phi, got.theta, got.psi) == pytest.approx((0.2, -0.1, 1.0), abs=2e-3)
    assert (got.p, got.q, got.r) == pytest.approx((0.3, -0.4, 0.5), abs=2e-3)
    assert got.acc == pytest.approx((1.0, -2.0, -9.0), abs=0.01)
    # the chip's x reads the body's y rate, its y the body's x; its pitch (about chip x) is the
    # body's pitch, its roll (about chip y) the body's roll
    assert got.raw["gyr"][:2] == pytest.approx([-0.4, 0.3], abs=2e-3)
    assert (got.raw["pitch"], got.raw["roll"]) == pytest.approx((-0.1, 0.2), abs=2e-3)


def test_a_repeated_raw_command_is_encoded_as_dronecan_encodes_it():
    # the codec reuses the previous single-frame encoding when the values repeat; against a
    # fresh encoding by dronecan itself, for every transfer id and for multi-frame commands
    fast, ref = DroneCanCodec(node_id=10), DroneCanCodec(node_id=10)
    for cmd in ([1000, 2000, 4000, 8191], [0, 0, 0, 0], list(range(0, 8000, 1000))):
        for tid in range(40):
            ref._last_command = None
            assert fast.raw_command(cmd) == ref.raw_command(cmd), (cmd, tid)
