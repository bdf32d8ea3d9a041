"""Issue 15 acceptance: a HIL session's MCAP against its own case names the emulated devices'
output quantisation (the emulated BNO055 reports its angle in steps of 1/900 rad) instead of
"a misfit remains"."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PY = str(ROOT / ".venv" / "bin" / "python") if (ROOT / ".venv" / "bin" / "python").exists() \
    else sys.executable

pytestmark = pytest.mark.timeout(300)


@pytest.mark.slow
def test_hil_session_mcap_names_the_emulated_output_quantisation(tmp_path):
    env = {**os.environ, "BENCH_LOG_DIR": str(tmp_path)}  # the session's logs stay in tmp_path
    hil = None
    for _ in range(2):  # a shared, loaded host can starve the emulated rig once (imu_stale)
        hil = subprocess.run([PY, "-m", "bench.cli", "hil", "testcases/hil_roll_emulated.yaml",
                              "--arm", "--json"], cwd=ROOT, env=env, capture_output=True,
                             text=True, timeout=200)
        if hil.returncode == 0:
            break
    assert hil.returncode == 0, hil.stderr[-2000:]
    record = json.loads(hil.stdout)["record"]
    assert Path(record).parent == tmp_path
    diag = subprocess.run([PY, "-m", "bench.cli", "diagnose", "--case",
                           "testcases/hil_roll_emulated.yaml", "--data", record, "--json"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=200)
    assert diag.returncode == 0, diag.stderr[-2000:]
    doc = json.loads(diag.stdout)
    rounded = [e for e in doc["effects"] if e["name"] == "quantization"
               and "output" in e["parameters"]]
    assert rounded, doc["effects"]
    assert rounded[0]["parameters"]["step"] == pytest.approx(1 / 900, rel=1e-6)
    assert doc["verdict"] != "unexplained"
    assert "a misfit remains" not in diag.stderr
    assert "quantisation" in diag.stderr or "rounds its output" in diag.stderr
