"""``bench sim``: CSV layout, --stop-time, --json summary, errors as one line with exit code 2."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from bench.cli import main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "testcases" / "systems" / "example.yaml"


def test_sim_writes_time_and_every_output(tmp_path, capsys):
    out = tmp_path / "ex.csv"
    assert main(["sim", str(EXAMPLE), "-o", str(out), "--stop-time", "1.0"]) == 0
    err = capsys.readouterr().err
    assert "1000 ticks to t = 1 s" in err and str(out) in err
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["time", "ref.y", "err.y", "ctrl.y", "limit.y", "limit.sat", "delay.y",
                       "plant.y", "sensor.y"]
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (1001, 9)
    np.testing.assert_array_equal(data[:, 0], np.arange(1001) * 1e-3)
    assert data[-1, 1] == np.deg2rad(10.0)  # exact round trip of the written floats


def test_sim_json_summary_is_the_only_stdout(tmp_path, capsys):
    out = tmp_path / "ex.csv"
    assert main(["sim", str(EXAMPLE), "-o", str(out), "--json"]) == 0
    cap = capsys.readouterr()
    summary = json.loads(cap.out)
    assert summary["ticks"] == 5000 and summary["stop_time_s"] == 5.0
    assert summary["signals"] == 8 and summary["stopped_by"] is None
    assert out.exists()


def test_sim_to_stdout_without_output(capsys):
    assert main(["sim", str(EXAMPLE), "--stop-time", "0.002"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("time,ref.y") and len(lines) == 4


def test_sim_errors_are_one_line_each_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("step_s: 0.001\nblocks:\n  g: {kind: gain, params: {k: 1}}\n")
    assert main(["sim", str(bad), "--stop-time", "1"]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:3: input g.u [*] is not connected" in err and "Traceback" not in err
    assert main(["sim", str(EXAMPLE), "--stop-time", "0.0105"]) == 2
    assert "not a whole number" in capsys.readouterr().err
    assert main(["sim", str(tmp_path / "missing.yaml")]) == 2
    assert "file not found" in capsys.readouterr().err
    nostop = tmp_path / "nostop.yaml"
    nostop.write_text("step_s: 0.001\nblocks:\n  c: {kind: constant, params: {value: 1}}\n")
    assert main(["sim", str(nostop)]) == 2
    assert "--stop-time" in capsys.readouterr().err
    assert main(["sim", str(EXAMPLE), "--json"]) == 2
    assert main(["sim", str(EXAMPLE), "-o", str(tmp_path / "no" / "dir.csv")]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_console_script_help_starts_without_numpy():
    code = ("import sys; from bench.cli import main; rc = main(['sim', '--help']); "
            "print('numpy' in sys.modules, rc)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "False 0"


def test_progress_observer_runs_alongside_the_csv_writer(tmp_path):
    import io

    from bench.cosim.commands import _CsvRows, _Progress
    from bench.cosim.master import Master
    from bench.cosim.yaml_system import load_system

    buf = io.StringIO()
    rows = _CsvRows(buf, block_rows=7)  # a block size that does not divide the run: last flush
    r = Master(load_system(EXAMPLE)).run(0.05, history=False,
                                         observers=[rows, _Progress(50, "test")])
    lines = buf.getvalue().splitlines()
    assert r.ticks == 50 and len(lines) == 52 and lines[-1].startswith("0.05,")
