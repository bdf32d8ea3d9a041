"""The benchmark harness's plumbing (never its timings): verdicts, misses, and one real child part."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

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


def _commands_part(**summary):
    return {"commands": {"status": "ok", "figures": {"rows": [], "summary": summary}}}


def test_command_rows_follow_their_limits():
    rows = _rows(_commands_part(floor_s=0.47, run_roll_lqg_over_floor=2.1, run_other_worst_over_floor=2.4,
                                run_other_worst="position_lqg_square", regress_serial_s=5.5,
                                regress_speedup_workers2=1.4, regress_workers2_cores=1.3,
                                diagnose_startup_over_floor=1.2, help_max_s=0.31,
                                help_slowest="bench diagnose --help", errors=["bench run x"]))
    assert _row(rows, "bench run roll_lqg")[1:] == ("2.10", "<= 2.0", "MISS")
    assert _row(rows, "bench run, other cases: worst (")[1:] == ("2.40", "<= 2.5", "ok")
    assert _row(rows, "bench run, other cases: worst case")[1] == "position_lqg_square"
    assert _row(rows, "bench regress testcases/ serial")[1:] == ("5.5", "<= 6 s", "ok")
    assert _row(rows, "bench regress --workers 2: speed-up")[1:] == ("1.40x", ">= 1.6x", "MISS")
    assert _row(rows, "bench diagnose, 1 s")[3] == "ok"
    assert _row(rows, "bench ... --help: slowest [s]")[1:] == ("0.31", "<= 0.3 s", "MISS")
    assert _row(rows, "bench run x: whole process")[1:] == ("error", "", "MISS")


def test_time_processes_limits_and_summary(tmp_path):
    """Plumbing only: the limits are set so that no timing decides a verdict."""
    from benchmarks.commands import Entry, summary, time_processes, why_workers_missed

    quick = [sys.executable, "-c", "pass"]
    rows = time_processes([Entry("bench run roll_lqg", quick, {"floor": quick}, 0.0),
                           Entry("bench run other", quick, {"floor": quick}, 1000.0, offset_s=0.1),
                           Entry("bench x --help", quick, offset_s=1000.0),
                           Entry("bench regress --workers 2", quick, {"serial": quick}, 1 / 1.6),
                           Entry("bench broken", [sys.executable, "-c", "raise SystemExit(3)"])],
                          runs=2, warmup=1, stream=open(tmp_path / "log", "w"))
    by = {r["name"]: r for r in rows}
    assert by["bench run roll_lqg"]["ok"] is False and by["bench run other"]["ok"] is True
    other = by["bench run other"]
    assert other["value"] == pytest.approx((other["command"]["median_s"] - 0.1)
                                           / other["reference"]["median_s"])
    assert len(other["command"]["runs_s"]) == 2
    assert by["bench x --help"]["reference"] is None and by["bench x --help"]["ok"] is True
    assert "exit 3" in by["bench broken"]["error"]
    s = summary(rows)
    assert s["errors"] == ["bench broken"] and s["help_count"] == 1 and s["run_other_worst"] == "other"
    assert s["regress_speedup_workers2"] == pytest.approx(1 / by["bench regress --workers 2"]["ratio_median"])
    slow = {**s, "regress_speedup_workers2": 1.2, "regress_workers2_cores": 1.1}
    assert why_workers_missed(slow).startswith("--workers 2 gave 1.20x: the two workers got 1.10 of")
    assert why_workers_missed({**s, "regress_speedup_workers2": 1.7}) is None


def test_timed_processes_cache_bytecode_outside_the_checkout(tmp_path):
    """Under PYTHONDONTWRITEBYTECODE (this machine) the timed processes still cache their
    bytecode, under the given folder, as an installation has it; without it the environment
    is left as it is."""
    from benchmarks.commands import process_environment

    mod = tmp_path / "src" / "probe_mod.py"
    mod.parent.mkdir()
    mod.write_text("X = 1\n")
    env = process_environment(tmp_path / "pyc", {**os.environ, "PYTHONDONTWRITEBYTECODE": "1",
                                                 "PYTHONPATH": str(mod.parent)})
    assert "PYTHONDONTWRITEBYTECODE" not in env
    subprocess.run([sys.executable, "-c", "import probe_mod"], env=env, check=True)
    assert list((tmp_path / "pyc").rglob("probe_mod*.pyc"))  # cached, under the folder given
    assert not (mod.parent / "__pycache__").exists()  # the source tree is not written
    plain = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    assert process_environment(tmp_path / "other", plain) == plain


def test_cpu_of_a_descendant_that_outlives_the_command_is_counted(tmp_path):
    """A fork server (``bench regress --workers``) outlives the command by a moment: its CPU
    time and its workers' are the command's.  The grandchild burns a fixed amount of CPU time."""
    from benchmarks.commands import Entry, adopt_orphans, time_processes

    if not adopt_orphans():
        pytest.skip("no PR_SET_CHILD_SUBREAPER here")
    burn = ("import time\nwhile time.process_time() < 0.3:\n    pass\n")
    orphaning = [sys.executable, "-c",
                 f"import subprocess, sys; subprocess.Popen([sys.executable, '-c', {burn!r}])"]
    rows = time_processes([Entry("orphaning", orphaning, {"plain": [sys.executable, "-c", "pass"]})],
                          runs=1, warmup=0, stream=open(tmp_path / "log", "w"))
    assert rows[0]["command"]["cpu_median_s"] >= 0.3
