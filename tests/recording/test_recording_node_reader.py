"""Acceptance: an independent reader (TypeScript @mcap/core under node) reads a bench MCAP.

The reader and its pinned npm packages live in ``tests/recording/node/`` (``package.json`` and
its lock file); ``.ci/run`` installs them from the npm registry (``npm ci``).  A test never fetches
anything: without the installed packages it is skipped with the command to run -- except under CI
(``CI`` set), where a missing reader is a failure, not a silent skip.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import orjson
import pytest
from recording_blocks import SPECS

from bench.recording.reader import Log

NODE_DIR = Path(__file__).parent / "node"
PACKAGES = json.loads((NODE_DIR / "package.json").read_text())["dependencies"]

pytestmark = pytest.mark.slow


def _missing() -> str | None:
    """Why the independent reader cannot run here, or None."""
    if shutil.which("node") is None:
        return "node is not installed"
    for name, version in PACKAGES.items():
        pkg = NODE_DIR / "node_modules" / name / "package.json"
        if not pkg.is_file() or json.loads(pkg.read_text())["version"] != version:
            return f"{name} {version} is not installed in {NODE_DIR}"
    return None


@pytest.fixture(scope="module")
def node_reader():
    why = _missing()
    if why:
        if os.environ.get("CI"):
            pytest.fail(f"{why}: .ci/run installs it with `npm ci --prefix tests/recording/node`")
        pytest.skip(f"{why}: the independent @mcap/core reader needs "
                    "`npm ci --prefix tests/recording/node` (as .ci/run does)")
    node = shutil.which("node")

    def read(path) -> dict:
        r = subprocess.run([node, str(NODE_DIR / "read_mcap.js"), str(path)], cwd=NODE_DIR,
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        return json.loads(r.stdout)

    return read


def test_node_reader_sees_channels_schemas_counts_and_values(node_reader, loop_log):
    js = node_reader(loop_log)
    log = Log(loop_log)
    topics = {c["topic"]: c for c in js["channels"]}
    assert set(topics) == set(log.channels) == {"/bench/events", "/bench/metrics", "/ref/roll",
                                                 "/controller/roll", "/plant/attitude", "/plant/rates",
                                                 "/bench/log"}
    assert all(c["messageEncoding"] == ("protobuf" if c["topic"] == "/bench/log" else "json")
               for c in js["channels"])
    assert topics["/controller/roll"]["metadata"]["period_ticks"] == "10"
    schemas = {s["id"]: s for s in js["schemas"]}
    att = schemas[topics["/plant/attitude"]["schemaId"]]
    assert att["encoding"] == "jsonschema"
    assert list(att["data"]["properties"]) == ["tick", "t_ns", "phi", "theta"]
    # counts from the indexed reader, the stream reader and the statistics record agree
    assert js["counts"] == {"/ref/roll": 3001, "/controller/roll": 301, "/plant/attitude": 3001,
                            "/plant/rates": 3001, "/bench/events": 3, "/bench/metrics": 1, "/bench/log": 3}
    assert {topics_by_id: n for topics_by_id, n in js["stream"]["counts"].items()} == \
        {str(c["id"]): js["counts"][c["topic"]] for c in js["channels"]}
    assert js["statistics"]["messageCount"] == sum(js["counts"].values())
    assert js["stream"]["done"] is True and js["ordered"] is True
    # a few decoded values equal the Python side's
    _, phi = log.series("/plant/attitude:phi")
    first, last = js["first"]["/plant/attitude"], js["last"]["/plant/attitude"]
    assert first["logTime"] == 0 and first["message"]["tick"] == 0
    assert last["logTime"] == 3_000_000_000 and last["message"]["t_ns"] == 3_000_000_000
    assert last["message"]["phi"] == phi[-1]
    assert js["first"]["/bench/events"]["message"]["kind"] == "step"
    assert js["last"]["/bench/metrics"]["message"]["specs"] == SPECS
    md = {m["name"]: m["metadata"] for m in js["metadata"]}
    assert md["bench"]["case"] == "loop" and orjson.loads(md["system"]["blocks"])[0]["name"] == "ref"
    assert js["attachments"] == [{"name": "loop.yaml", "mediaType": "application/yaml",
                                  "size": len(b"name: loop\nseed: 1\n")}]


def test_node_reader_reads_a_recovered_log(node_reader, loop_log, tmp_path):
    from bench.recording.recover import recover

    data = loop_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) // 2])
    r = recover(cut, tmp_path / "fixed.mcap")
    js = node_reader(tmp_path / "fixed.mcap")
    assert sum(js["counts"].values()) == r.messages > 0
    assert js["stream"]["done"] is True


def test_node_reader_reads_a_log_recovered_from_a_damaged_chunk(node_reader, loop_log, tmp_path):
    from mcap.reader import make_reader

    from bench.recording.recover import recover

    with loop_log.open("rb") as fh:
        second = make_reader(fh).get_summary().chunk_indexes[1]
    data = bytearray(loop_log.read_bytes())
    data[second.chunk_start_offset + second.chunk_length - 50] ^= 0x04  # inside its compressed data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    r = recover(bad, tmp_path / "fixed.mcap")
    js = node_reader(tmp_path / "fixed.mcap")
    assert r.state == "damaged" and r.losses["lost_chunks"] == 1
    kept = Log(loop_log).info().messages - r.losses["lost_messages"]
    assert sum(js["counts"].values()) == r.messages == kept
    assert js["stream"]["done"] is True and js["counts"]["/bench/metrics"] == 1


def test_node_reader_reads_imported_logs(node_reader, tmp_path):
    """ULog, DataFlash and ROS 2 imports (JSON, and protobuf /tf and /bench/log) by @mcap/core."""
    from log_writers import write_dataflash, write_ros2_bag, write_ulog_spec

    from bench.recording.imports import import_log

    sources = [write_ulog_spec(tmp_path / "f.ulg"), write_dataflash(tmp_path / "f.bin"),
               write_ros2_bag(tmp_path / "bag", [(1.0, 0.0, 0.0, 0.0)] * 20)]
    for i, src in enumerate(sources):
        out = tmp_path / f"import{i}.mcap"
        r = import_log(src, out)
        js = node_reader(out)
        assert sum(js["counts"].values()) == r.messages == Log(out).info().messages
        assert js["stream"]["done"] is True and js["ordered"] is True
        encodings = {c["topic"]: c["messageEncoding"] for c in js["channels"]}
        if i < 2:  # the PX4 and ArduPilot mappings give a pose: Foxglove's transforms
            assert encodings["/tf"] == "protobuf" and encodings["/vehicle"] == "json"
