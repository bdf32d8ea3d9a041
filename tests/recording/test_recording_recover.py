"""`bench log recover` chunk by chunk: damaged chunks, garbage and cuts in a real case log.

The reference is the ``mcap`` library's own reader on the intact original: every message of every
chunk the damage did not touch must come back, byte for byte, in the recovered file (read back by
the library too), and what was lost is reported with its message count and time range.
"""

from __future__ import annotations

import io
import json
from collections import Counter

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader, breakup_chunk
from test_recording_roll_lqg import record_case

from bench.cli import main
from bench.recording.reader import Log
from bench.recording.recover import recover


@pytest.fixture(scope="module")
def case_log(tmp_path_factory):
    """A recorded roll_lqg case (9 chunks, ~56 000 messages, the verdict in the last chunk)."""
    return record_case(tmp_path_factory.mktemp("case") / "roll_lqg.mcap")


def _key(topic, m):
    return topic, m.log_time, m.publish_time, m.sequence, bytes(m.data)


@pytest.fixture(scope="module")
def reference(case_log):
    """Per chunk, by the mcap library: byte range, time range and its messages (as keys)."""
    data = case_log.read_bytes()
    with case_log.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    chunks = []
    for ci in summary.chunk_indexes:
        raw = data[ci.chunk_start_offset:ci.chunk_start_offset + ci.chunk_length]
        rec = next(iter(StreamReader(io.BytesIO(raw), skip_magic=True, emit_chunks=True).records))
        assert isinstance(rec, Chunk)
        msgs = [_key(topics[m.channel_id], m) for m in breakup_chunk(rec, validate_crc=True)]
        chunks.append({"start": ci.chunk_start_offset, "end": ci.chunk_start_offset + ci.chunk_length,
                       "data_at": ci.chunk_start_offset + ci.chunk_length - ci.compressed_size,
                       "t0": ci.message_start_time, "t1": ci.message_end_time, "messages": msgs})
    assert len(chunks) >= 6
    return chunks


def _library_messages(path) -> Counter:
    """Every message of ``path`` as the mcap library's indexed reader returns it."""
    with open(path, "rb") as fh:
        # file order: a multiset needs no log-time merge (half of the reader's time)
        return Counter(_key(ch.topic, m) for _, ch, m in make_reader(fh).iter_messages(log_time_order=False))


def _expected(reference, lost: set[int]) -> Counter:
    return Counter(k for i, c in enumerate(reference) if i not in lost for k in c["messages"])


def _damage(case_log, tmp_path, edit) -> tuple:
    data = bytearray(case_log.read_bytes())
    edit(data)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    return bad, recover(bad, tmp_path / "fixed.mcap")


@pytest.mark.parametrize("which", range(9))
def test_a_flipped_bit_loses_only_its_chunk(case_log, reference, tmp_path, capsys, which):
    c = reference[which]
    pos = (c["data_at"] + c["end"]) // 2

    def flip(data):
        data[pos] ^= 0x10
    bad, r = _damage(case_log, tmp_path, flip)
    assert _library_messages(tmp_path / "fixed.mcap") == _expected(reference, {which})
    total = sum(len(x["messages"]) for x in reference)
    assert r.state == "damaged" and r.messages == total - len(c["messages"])
    (loss,) = r.losses["lost"]
    assert loss["kind"] == "chunk" and loss["offset"] == c["start"] 
    assert any(w in loss["reason"].lower() for w in ("crc", "decompress"))
    assert loss["messages"] == len(c["messages"])
    assert sum(loss["topics"].values()) == len(c["messages"])
    assert (loss["start_s"], loss["end_s"]) == (c["t0"] / 1e9, c["t1"] / 1e9)
    assert r.losses["expected_messages"] == r.messages + len(c["messages"])
    # the run's verdict survives unless it was in the damaged chunk
    original = Log(case_log).metrics()
    has_metrics = any(k[0] == "/bench/metrics" for k in c["messages"])
    assert (Log(tmp_path / "fixed.mcap").metrics() == original) is not has_metrics
    # the command says it in one line, and --json carries the same
    code = main(["log", "recover", str(bad), "-o", str(tmp_path / "cli.mcap")])
    out, err = capsys.readouterr()
    assert code == 0 and len(err.strip().splitlines()) == 1
    assert f"lost chunk at byte {c['start']} ({len(c['messages'])} messages, t = {c['t0'] / 1e9:.3f}" in err
    code = main(["log", "recover", str(bad), "-o", str(tmp_path / "cli.mcap"), "--json"])
    out, _ = capsys.readouterr()
    assert json.loads(out)["losses"]["lost"][0]["messages"] == len(c["messages"])


@pytest.mark.parametrize("which", [1, 4, 7])
def test_a_damaged_length_is_skipped_by_resynchronising(case_log, reference, tmp_path, which):
    c = reference[which]

    def garble(data):  # the chunk's record length: the framing itself is lost
        data[c["start"] + 1:c["start"] + 9] = b"\xff" * 8
    _, r = _damage(case_log, tmp_path, garble)
    assert _library_messages(tmp_path / "fixed.mcap") == _expected(reference, {which})
    (loss,) = r.losses["lost"]
    # the message indexes after the lost chunk still say what it held
    assert loss["kind"] == "bytes" and loss["messages"] == len(c["messages"])
    assert (loss["start_s"], loss["end_s"]) == (c["t0"] / 1e9, c["t1"] / 1e9)


def test_inserted_garbage_loses_nothing(case_log, reference, tmp_path):
    rng = np.random.default_rng(3)
    junk = rng.integers(0, 256, 5000, dtype=np.uint8).tobytes()

    def insert(data):
        at = reference[3]["start"]
        data[at:at] = junk
    _, r = _damage(case_log, tmp_path, insert)
    assert _library_messages(tmp_path / "fixed.mcap") == _expected(reference, set())
    (loss,) = r.losses["lost"]
    assert loss["kind"] == "bytes" and loss["bytes"] == len(junk) and loss["messages"] is None


@pytest.mark.slow  # 24 random flips; test_a_flipped_bit_loses_only_its_chunk covers each chunk
def test_random_bit_flips_keep_every_untouched_chunk(case_log, reference, tmp_path):
    size = case_log.stat().st_size
    rng = np.random.default_rng(11)
    everything = _expected(reference, set())
    for pos in rng.integers(8, size, 24).tolist():
        def flip(data, pos=pos):
            data[pos] ^= 1 << int(rng.integers(8))
        _, r = _damage(case_log, tmp_path, flip)
        got = _library_messages(tmp_path / "fixed.mcap")
        touched = {i for i, c in enumerate(reference) if c["start"] <= pos < c["end"]}
        # nothing invented, and every chunk the flip did not touch is back whole
        assert not (got - everything), pos
        assert not (_expected(reference, touched) - got), pos
        assert r.messages == sum(got.values())


def test_every_cut_keeps_the_chunks_before_it(case_log, reference, tmp_path):
    data = case_log.read_bytes()
    for cut_at in np.linspace(reference[0]["start"], len(data) - 40, 20).astype(int).tolist():
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[:cut_at])
        r = recover(cut, tmp_path / "fixed.mcap")
        whole = {i for i, c in enumerate(reference) if c["end"] <= cut_at}
        got = _library_messages(tmp_path / "fixed.mcap")
        assert got == _expected(reference, set(range(len(reference))) - whole), cut_at
        # a cut inside a record is a lost tail; a cut between records loses nothing but the footer
        assert r.state == "truncated" and [x["kind"] for x in r.losses["lost"]] in ([], ["tail"])


def test_info_reports_a_damaged_log(case_log, reference, tmp_path, capsys):
    def flip(data):
        data[reference[2]["data_at"] + 100] ^= 0x01
    bad, _ = _damage(case_log, tmp_path, flip)
    code = main(["log", "info", str(bad), "--json"])
    out, _ = capsys.readouterr()
    info = json.loads(out)
    assert code == 0 and info["complete"] is False and info["truncation"]["state"] == "damaged"
    assert info["truncation"]["lost_chunks"] == 1 and info["metrics"]["verdict"] == "pass"
    assert info["truncation"]["lost_messages"] == len(reference[2]["messages"])
    code = main(["log", "info", str(bad)])
    _, err = capsys.readouterr()
    assert "DAMAGED" in err and "lost chunk at byte" in err


def test_a_damaged_schema_record_is_replaced_by_its_summary_copy(case_log, tmp_path, capsys):
    """Found by the MCAP fuzz suite: a schema whose JSON bytes were hit, in a file that still frames."""
    data = bytearray(case_log.read_bytes())
    at = data.index(b'"properties"')  # inside the first JSON Schema of the data section
    data[at + 3] = 0xA2  # not UTF-8, not JSON
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    r = recover(bad, tmp_path / "fixed.mcap")
    assert [x["kind"] for x in r.losses["lost"]] == ["record"] and r.losses["lost_messages"] == 0
    assert r.messages == Log(case_log).info().messages
    fixed = Log(tmp_path / "fixed.mcap")
    assert fixed.complete and all(fixed.schema_of(t) == Log(case_log).schema_of(t)
                                  for t in fixed.channels if fixed.channels[t].message_encoding == "json")
    code = main(["log", "export", str(bad), "--csv", str(tmp_path / "csv")])
    _, err = capsys.readouterr()
    assert code == 2 and "damaged MCAP log" in err and len(err.strip().splitlines()) == 1
