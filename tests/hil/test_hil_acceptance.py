"""HIL acceptance: `bench hil testcases/hil_roll_emulated.yaml --arm` flies the roll LQG against
the emulated rig in its own process (slcan + BNO055 over pty pairs) at 100 Hz for 10 s, meets the
roll spec, and the MCAP holds the session with timing statistics and raw frames."""

from __future__ import annotations

import json
import subprocess

import pytest
from hil_helpers import PY, ROOT, retry_if_starved

from bench.recording.reader import Log

pytestmark = pytest.mark.timeout(180)


@pytest.mark.slow
def test_bench_hil_roll_case_meets_the_roll_spec(tmp_path):
    def run():
        return subprocess.run([PY, "-m", "bench.cli", "hil", "testcases/hil_roll_emulated.yaml", "--arm",
                               "--json"],
                              cwd=ROOT, capture_output=True, text=True, timeout=150)

    proc = retry_if_starved(run, tmp_path / "hil_roll_emulated_rig.jsonl",
                            lambda p: p.stdout and json.loads(p.stdout)["reason"] == "imu_stale")
    out = json.loads(proc.stdout)  # --json: only JSON on stdout
    assert proc.returncode == 0, (out["reason"], out["detail"], proc.stderr[-2000:])
    assert out["armed"] and out["reason"] is None and out["preflight"]["passed"]
    res = out["result"]
    assert res["verdict"] == "pass" and res["spec_row"] == "roll"
    assert {s["metric"] for s in res["specs"]} >= {"settling_time_s", "overshoot_pct", "control_effort"}
    assert out["timing"]["rate_hz"] == 100 and out["timing"]["periods"] >= 1000
    log = Log(out["record"])
    assert log.complete
    for topic in ("/hil/can", "/hil/serial", "/hil/timing", "/hil/timing/period", "/plant/attitude",
                  "/controller", "/bench/events"):
        assert topic in log.channels, topic
    kinds = [e["kind"] for e in log.events()]
    assert kinds.index("preflight") < kinds.index("first_nonzero_command")
    assert log.metrics()["verdict"] == "pass"
    t, phi = log.series("/plant/attitude:phi")
    assert phi.max() > 0.17  # the 10 deg step was flown
    cmds = [e for e in map(json.loads, open(out["rig_log"])) if e["event"] == "cmd"]
    assert any(any(e["cmd"]) for e in cmds) and not any(cmds[-1]["cmd"])  # spun, then left at zero
    # the HIL session's MCAP is a record `bench diagnose --case` reads (wall-clock time
    # base, /controller and /plant topics): the case's own model explains it to within a few %
    diag = subprocess.run([PY, "-m", "bench.cli", "diagnose", "--case", "testcases/hil_roll_emulated.yaml",
                           "--data", out["record"], "--json"], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert diag.returncode == 0, diag.stderr[-2000:]
    doc = json.loads(diag.stdout)
    schema = json.loads((ROOT / "docs/schemas/diagnose_output.schema.json").read_text())
    import jsonschema

    jsonschema.validate(doc, schema)
    assert doc["record"]["samples"] >= 900
    assert doc["nrmse_before"] < 0.05 and doc["nrmse_after"] <= doc["nrmse_before"]
