"""The benchmark harness's plumbing (never its timings): verdicts, misses, and one real child part."""

import json
import subprocess
import sys
from pathlib import Path

from benchmarks.__main__ import _rows, print_table

ROOT = Path(__file__).resolve().parents[2]


def _parts(**kw):
    base = {"fmu": {"status": "ok", "figures": {"bench_vs_fmpy": 0.3, "overhead_vs_bare_us": 1.0,
                                                  "bench_us_per_step": 4.0}},
            "closed": {"status": "ok", "figures": {"rtf_unrecorded": 150.0, "ratio_to_plant_floor": 2.0,
                                                     "rtf_plant_only": 300.0, "rtf_recorded": 40.0}}}
    base.update(kw)
    return base


def _row(rows, start):
    return next(r for r in rows if r[0].startswith(start))


def test_verdicts_follow_the_targets():
    rows = _rows(_parts())
    assert _row(rows, "FMU stepping: bench / fmpy")[1:] == ("0.300", "<= 0.5", "ok")
    assert _row(rows, "roll_lqg unrecorded: real-time")[3] == "MISS"  # 150x < 200x
    assert _row(rows, "roll_lqg recorded")[3] == "ok"
    assert _row(rows, "roll_lqg unrecorded / plant-only")[3] == "ok"


def test_a_part_over_budget_is_a_miss_and_a_skipped_one_is_not():
    rows = _rows(_parts(scale={"status": "over budget (30 s)", "wall_s": 30.0}))
    assert _row(rows, "scale-out: serial / 2 workers")[1:] == ("over budget (30 s)", ">= 1.6x", "MISS")
    assert _row(rows, "Monte Carlo roll_lqg")[1:] == ("skipped", "", "")
    assert _row(rows, "diagnose: CPU s, 40 s")[3] == ""  # skipped: no verdict


def test_table_prints_every_row(capsys):
    out = {"date": "2026-01-01T00:00:00+00:00", "quick": True, "wall_s": 1.0,
           "machine": {"cpus": 2, "platform": "x", "python": "3.11", "loadavg_at_start": None},
           "rows": [dict(zip(("figure", "value", "target", "verdict"), r)) for r in _rows(_parts())]}
    print_table(out)
    text = capsys.readouterr().out
    assert "(quick)" in text and text.count("\n") == len(out["rows"]) + 2


def test_a_child_part_prints_its_figures_as_json():
    proc = subprocess.run([sys.executable, "-m", "benchmarks", "--part", "fmu", "--quick"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    figures = json.loads(proc.stdout.strip().splitlines()[-1])
    assert figures["steps"] == 2000
    assert figures["bench_us_per_step"] > 0 and figures["bench_vs_fmpy"] > 0
