"""Recorder: channels per port group, rates, values, events/metrics/raw, chunk bounds, determinism."""

from __future__ import annotations

import base64

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader
from recording_blocks import SPECS, record_loop, roll_loop

from bench.cosim.master import Master
from bench.errors import ConfigError, DataError, NonFiniteError
from bench.recording.reader import Log, read_fields
from bench.recording.recorder import Recorder


def test_topics_counts_and_values_match_the_run(tmp_path):
    res, rec = record_loop(tmp_path / "a.mcap", duration=2.0)
    # read with the mcap library's own reader (summary, indexes) as a first independent check
    with open(tmp_path / "a.mcap", "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        counts = {c.topic: summary.statistics.channel_message_counts.get(i, 0)
                  for i, c in summary.channels.items()}
        schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        decoded = {}
        for schema, channel, msg in reader.iter_messages(topics=["/plant/attitude"]):
            decoded.setdefault(channel.topic, []).append((msg.log_time, orjson.loads(msg.data)))
    # every event also on /bench/log as Foxglove's Log message
    assert counts == {"/ref/roll": 2001, "/controller/roll": 201, "/plant/attitude": 2001,
                      "/plant/rates": 2001, "/bench/events": 3, "/bench/metrics": 1, "/bench/log": 3}
    assert schemas["/plant/attitude"].encoding == "jsonschema"
    props = orjson.loads(schemas["/plant/attitude"].data)["properties"]
    assert list(props) == ["tick", "t_ns", "phi", "theta"]
    assert props["phi"]["description"] == "unit: rad"
    msgs = decoded["/plant/attitude"]
    for k in (0, 1, 999, 2000):
        log_time, m = msgs[k]
        assert m["tick"] == k and m["t_ns"] == k * 1_000_000 == log_time
        # shortest round-trip JSON numbers: the recorded value is the simulated one, bit for bit
        assert m["phi"] == res["plant.phi"][k] and m["theta"] == res["plant.theta"][k]
    log = Log(tmp_path / "a.mcap")
    t, u = log.series("/controller/roll:tau_x")
    assert np.allclose(np.diff(t), 0.01)
    assert np.array_equal(u, res["controller.tau_x"][::10])


def test_read_fields_contract(loop_log):
    out = read_fields(loop_log, ["/plant/attitude:phi", "/plant/rates:p"])
    t, phi = out["/plant/attitude:phi"]
    assert t.shape == phi.shape == (3001,) and t[-1] == pytest.approx(3.0)
    assert phi[-1] == pytest.approx(0.1, abs=0.01)  # the step settled
    with pytest.raises(DataError, match="did you mean 'phi'"):
        read_fields(loop_log, ["/plant/attitude:ph"])
    with pytest.raises(DataError, match="no topic '/plant/atitude'.*did you mean '/plant/attitude'"):
        read_fields(loop_log, ["/plant/atitude:phi"])
    with pytest.raises(DataError, match="expected TOPIC:FIELD"):
        read_fields(loop_log, ["plant.phi"])


def test_metadata_attachments_events_metrics(loop_log, tmp_path):
    log = Log(loop_log)
    md = log.metadata
    assert md["bench"]["case"] == "loop" and md["bench"]["seed"] == "1"
    assert md["bench"]["parameters"] == {"gain": 20.0} and md["bench"]["bench_version"]
    assert md["system"]["step_s"] == "0.001"
    assert [b["name"] for b in md["system"]["blocks"]] == ["ref", "controller", "plant"]
    assert md["run"]["ticks"] == "3000"
    assert log.attachments == {"loop.yaml": b"name: loop\nseed: 1\n"}
    ev = log.events()
    assert [e["kind"] for e in ev] == ["step", "saturation_on", "saturation_off"]
    assert ev[0]["tick"] == 500 and ev[0]["t_ns"] == 500_000_000 and ev[0]["signal"] == "plant.phi"
    m = log.metrics()
    assert m["verdict"] == "fail" and m["specs"] == SPECS and m["t_ns"] == 3_000_000_000
    ch = log.channels["/controller/roll"].metadata
    assert ch["block"] == "controller" and ch["period_ticks"] == "10" and float(ch["rate_hz"]) == 100.0
    assert ch["limit"] == "0.5"  # the block's own output limit, for the saturation shading
    assert "limit" not in log.channels["/plant/attitude"].metadata
    # attachments given as a Path and as bytes
    f = tmp_path / "case.yaml"
    f.write_text("a: 1\n")
    with Recorder(tmp_path / "b.mcap", attachments={"case.yaml": f, "blob.bin": b"\x00\x01"}):
        pass
    assert Log(tmp_path / "b.mcap").attachments == {"case.yaml": b"a: 1\n", "blob.bin": b"\x00\x01"}


def test_raw_topics_for_hil_frames(tmp_path):
    with Recorder(tmp_path / "raw.mcap") as rec:
        rec.write("/hil/can/rx", 1_500_000, {"id": 0x401, "data": b"\x01\x02\xff", "ext": True}, tick=1)
        rec.write("/hil/can/rx", 2_500_000, {"id": 0x402, "data": b"", "ext": False}, tick=2)
        rec.event(0.002, "failsafe", reason="stale IMU")
    log = Log(tmp_path / "raw.mcap")
    t, msgs = log.messages("/hil/can/rx")
    assert t.tolist() == [1_500_000, 2_500_000]
    assert base64.b64decode(msgs[0]["data"]) == b"\x01\x02\xff" and msgs[0]["tick"] == 1
    schema = log.schema_of("/hil/can/rx")["properties"]
    assert schema["data"] == {"type": "string", "contentEncoding": "base64"}
    assert schema["id"] == {"type": "integer"}
    assert log.events()[0]["reason"] == "stale IMU"
    with pytest.raises(ConfigError, match="starting with '/'"):
        Recorder(tmp_path / "x.mcap").write("can", 0, {})


def test_decimation(tmp_path):
    master = Master(roll_loop())
    with Recorder(tmp_path / "d.mcap", decimation={"/plant/rates": 10, "/controller/roll": 2}) as rec:
        master.run(1.0, observers=[rec])
    log = Log(tmp_path / "d.mcap")
    counts = {t.topic: t.count for t in log.info().topics}
    assert counts["/plant/rates"] == 101 and counts["/controller/roll"] == 51
    assert counts["/plant/attitude"] == 1001
    with pytest.raises(ConfigError, match="unknown topic '/plant/rate'.*did you mean '/plant/rates'"):
        Master(roll_loop()).run(0.01, observers=[Recorder(tmp_path / "e.mcap",
                                                          decimation={"/plant/rate": 2})])
    with pytest.raises(ConfigError, match="integer >= 1"):
        Recorder(tmp_path / "f.mcap", decimation={"/plant/rates": 0})


def test_chunks_are_bounded_in_time_and_bytes(tmp_path):
    _, rec = record_loop(tmp_path / "c.mcap", duration=3.0, chunk_s=0.25)
    with open(tmp_path / "c.mcap", "rb") as fh:
        idx = make_reader(fh).get_summary().chunk_indexes
    # channels 1 to 3 are /bench/events, /bench/metrics and /bench/log (posted after the run, in
    # a chunk of their own); every chunk of signals spans less than chunk_s
    spans = [(c.message_end_time - c.message_start_time) / 1e9 for c in idx
             if max(c.message_index_offsets) > 3]
    assert len(spans) == 13 and max(spans) < 0.25  # 12 full chunks and the tick at t = 3 s
    _, rec = record_loop(tmp_path / "b.mcap", duration=3.0, chunk_bytes=16 * 1024)
    with open(tmp_path / "b.mcap", "rb") as fh:
        idx = make_reader(fh).get_summary().chunk_indexes
    assert max(c.uncompressed_size for c in idx) <= 16 * 1024 * 1.25  # estimate-based bound
    assert len(idx) > 3 * 3  # more than one chunk per simulated second


def test_same_seed_gives_byte_identical_payloads(tmp_path):
    def payloads(path):
        return [(topic, seq, lt, bytes(p)) for topic, seq, lt, p in Log(path).iter_raw()]

    record_loop(tmp_path / "a.mcap", seed=7, noise=0.02)
    record_loop(tmp_path / "b.mcap", seed=7, noise=0.02)
    record_loop(tmp_path / "c.mcap", seed=8, noise=0.02)
    a, b, c = payloads(tmp_path / "a.mcap"), payloads(tmp_path / "b.mcap"), payloads(tmp_path / "c.mcap")
    assert len(a) == len(b) > 9000 and a == b
    assert a != c and len(a) == len(c)


def test_a_failing_run_still_leaves_a_complete_log(tmp_path):
    from recording_blocks import Axis

    class Blows(Axis):
        def step(self, t, h):
            super().step(t, h)
            if t >= 0.3:
                self.y[0] = float("nan")

    s = roll_loop()
    s.blocks["plant"] = Blows("plant")
    with pytest.raises(NonFiniteError):
        with Recorder(tmp_path / "x.mcap") as rec:
            Master(s).run(1.0, observers=[rec])
    log = Log(tmp_path / "x.mcap")
    assert log.complete
    assert log.events()[-1]["kind"] == "run_aborted"
    assert log.info().end_s == pytest.approx(0.3, abs=0.002)


def test_wall_clock_log_time_keeps_tick_time_in_messages(tmp_path):
    import time

    before = time.time_ns()
    with Recorder(tmp_path / "w.mcap", wall_clock=True) as rec:
        created = time.time_ns()
        Master(roll_loop()).run(0.2, observers=[rec])
        rec.event(0.1, "fault", what="test")
        rec.write("/hil/can", 5_000_000, {"id": 1})
    after = time.time_ns()
    log = Log(tmp_path / "w.mcap")
    lt, msgs = log.messages("/plant/attitude")
    assert before <= lt[0] <= lt[-1] <= after and np.all(np.diff(lt) >= 0)
    assert [m["t_ns"] for m in msgs[:3]] == [0, 1_000_000, 2_000_000]
    t, _ = log.series("/plant/attitude:phi")  # signals are read on the tick time
    assert t[-1] == pytest.approx(0.2)
    # events and raw frames: log time = recorder creation wall time + their time offset
    ev_lt, ev = log.messages("/bench/events")
    assert ev[0]["t_ns"] == 100_000_000 and before <= ev_lt[0] - 100_000_000 <= created
    assert ev_lt[0] - 100_000_000 == rec.wall0_ns
    can_lt, _ = log.messages("/hil/can")
    assert can_lt[0] == rec.wall0_ns + 5_000_000


def test_ticks_with_gaps_record_only_due_ticks(tmp_path):
    """An observer may see non-consecutive ticks (a real-time loop that skipped some)."""
    master = Master(roll_loop())
    rec = Recorder(tmp_path / "g.mcap")
    rec.start(master)
    Y = master.Y.copy()
    for k in (0, 1, 2, 5, 10, 11, 20, 25):
        Y[:] = k
        rec.tick(k, k * master.h, Y)
    rec.close()
    log = Log(tmp_path / "g.mcap")
    t, u = log.series("/controller/roll:tau_x")
    assert np.rint(t * 1000).tolist() == [0, 10, 20] and u.tolist() == [0.0, 10.0, 20.0]
    t, phi = log.series("/plant/attitude:phi")
    assert phi.tolist() == [0.0, 1.0, 2.0, 5.0, 10.0, 11.0, 20.0, 25.0]


def test_write_only_recorder_chunks_by_time(tmp_path):
    """Without a run (an identification experiment writing samples), chunks still close every chunk_s."""
    with Recorder(tmp_path / "x.mcap", chunk_s=0.5) as rec:
        for k in range(3000):  # 3 s at 1 kHz
            rec.write("/sysid/sample", k * 1_000_000, {"m_cmd": k / 3000, "thrust_n": 0.1 * k})
    with open(tmp_path / "x.mcap", "rb") as fh:
        idx = make_reader(fh).get_summary().chunk_indexes
    assert len(idx) == 6 and all(c.message_end_time - c.message_start_time < 500_000_000 for c in idx)
    t, v = Log(tmp_path / "x.mcap").series("/sysid/sample:thrust_n")
    assert t.size == 3000 and v[-1] == pytest.approx(299.9)
