"""A run whose log cannot be written leaves no result beside it.

Guards against what a full disk while recording once gave: a traceback, exit 1, and the previous
run's ``.json`` next to the truncated MCAP as if it were this run's.  Here the kernel refuses the
writes for real: ``bench run`` runs in a child process whose file-size limit (``RLIMIT_FSIZE``) is
far below the log's size, with SIGXFSZ ignored, so every write past the limit fails with EFBIG as it
would on a full disk (ENOSPC takes the same path through the recorder).
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]

# bench's main() with the result folder moved under the test's tmp_path (the default is the
# checkout's logs/, which a test must not touch) and the file-size limit applied
RUNNER = r"""
import os, resource, signal, sys
from pathlib import Path
os.environ["BENCH_LOG_DIR"] = sys.argv[1] + "/logs"
limit = int(sys.argv[2])
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
from bench.cli import main
sys.exit(main(sys.argv[3:]))
"""


def _case(tmp_path: Path) -> Path:
    doc = yaml.safe_load((ROOT / "testcases" / "roll_lqg.yaml").read_text())
    doc.update(plant={"python": "quadrotor"}, controller=str(ROOT / "testcases" / doc["controller"]),
               duration_s=3.0, record="roll.mcap")
    (tmp_path / "specs.yaml").write_text((ROOT / "testcases" / "specs.yaml").read_text())
    p = tmp_path / "roll.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def _run(tmp_path, limit, *args):
    return subprocess.run([sys.executable, "-c", RUNNER, str(tmp_path), str(limit), *args],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)


@pytest.mark.skipif(sys.platform != "linux", reason="RLIMIT_FSIZE/SIGXFSZ semantics of Linux")
def test_full_disk_while_recording_is_one_line_and_leaves_no_stale_result(tmp_path):
    case = _case(tmp_path)
    ok = _run(tmp_path, 2**40, "run", str(case))  # a previous, complete run
    assert ok.returncode == 0, ok.stderr
    result = tmp_path / "logs" / "roll.json"  # beside its log, named as the log
    assert json.loads(result.read_text())["verdict"] == "pass"
    mcap = tmp_path / "logs" / "roll.mcap"
    assert mcap.stat().st_size > 200_000

    bad = _run(tmp_path, 100_000, "run", str(case))
    lines = bad.stderr.strip().splitlines()
    assert bad.returncode == 2 and "Traceback" not in bad.stderr, bad.stderr
    assert len(lines) == 1 and lines[0].startswith("bench: error: "), lines
    assert not result.exists()  # the previous run's result is gone, not left beside this log
    assert not list(result.parent.glob(".roll.json.*"))  # and no temporary file


def test_result_json_is_replaced_atomically(tmp_path):
    from bench.cases.result import CaseResult
    from bench.errors import OutputError

    p = tmp_path / "r.json"
    CaseResult(case="a", file="a.yaml", verdict="pass").write(p)
    CaseResult(case="b", file="b.yaml", verdict="fail").write(p)
    assert json.loads(p.read_text())["case"] == "b"
    assert [f.name for f in tmp_path.iterdir()] == ["r.json"]
    (tmp_path / "file").write_text("")  # a folder that cannot be made: one error, nothing left
    with pytest.raises(OutputError, match="cannot write the result"):
        CaseResult(case="c", file="c.yaml", verdict="pass").write(tmp_path / "file" / "r.json")
