"""``bench fmu info/run/build``: output formats and exit codes (0 ok, 2 one-line errors)."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import zipfile
from pathlib import Path

import pytest

from bench.blocks.fmu_build import ensure_fmu
from bench.blocks.fmu_run import format_value
from bench.cli import main

FMUS = Path(__file__).resolve().parents[2] / "fmus"


@pytest.fixture(scope="module")
def lag():
    return {2: ensure_fmu(FMUS / "lag.fmu"), 3: ensure_fmu(FMUS / "lag.fmi3.fmu")}


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def one_line_error(capsys, code, argv, pattern):
    assert main(argv) == code
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert re.search(pattern, err), err


@pytest.mark.parametrize("version", [2, 3])
def test_info_json(capsys, lag, version):
    assert main(["fmu", "info", str(lag[version]), "--json"]) == 0
    out = capsys.readouterr()
    d = json.loads(out.out)
    assert d["fmi_version"] == f"{version}.0"
    assert d["model_name"] == "lag"
    assert d["interfaces"]["co_simulation"]["can_get_and_set_fmu_state"] is True
    by_name = {v["name"]: v for v in d["variables"]}
    assert by_name["T"]["unit"] == "s" and by_name["T"]["causality"] == "parameter"
    assert by_name["y"]["depends_on"] == []
    assert d["default_experiment"]["step_size"] == 0.001


def test_info_table_goes_to_stderr(capsys, lag):
    assert main(["fmu", "info", str(lag[2])]) == 0
    out = capsys.readouterr()
    assert out.out == ""
    assert "lag (FMI 2.0)" in out.err and "time constant" not in out.err.splitlines()[0]


@pytest.mark.parametrize("version", [2, 3])
def test_run_writes_reference_layout_csv(tmp_path, capsys, lag, version):
    out = tmp_path / "lag_out.csv"
    argv = ["fmu", "run", str(lag[version]), "--step-size", "0.01", "--stop-time", "0.5",
            "--start", "u=2", "--start", "T=0.1", "-o", str(out)]
    assert main(argv) == 0
    header, rows = read(out)
    assert header == ["time", "y"]
    assert len(rows) == 51
    assert rows[0] == ["0", "0"]
    for t, y in rows:
        assert float(y) == pytest.approx(2 * (1 - math.exp(-float(t) / 0.1)), abs=1e-9)
    assert rows[19][0] == repr(19 * 0.01)  # t = k*h, printed shortest round-trip


@pytest.mark.parametrize("version", [2, 3])
def test_run_stops_where_the_fmu_terminates(tmp_path, capsys, version):
    fmu = ensure_fmu(FMUS / ("stop_at.fmu" if version == 2 else "stop_at.fmi3.fmu"))
    out = tmp_path / "stop.csv"
    assert main(["fmu", "run", str(fmu), "--stop-time", "1", "--step-size", "0.1",
                 "--start", "stop_time=0.3", "-o", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["stopped_by"] == "fmu" and summary["stop_time"] == pytest.approx(0.3)
    header, rows = read(out)
    assert [r[0] for r in rows] == ["0", "0.1", "0.2", repr(3 * 0.1)]


def test_run_uses_default_experiment(tmp_path, capsys, lag):
    out = tmp_path / "d.csv"
    assert main(["fmu", "run", str(lag[3]), "-o", str(out)]) == 0
    _, rows = read(out)
    assert len(rows) == 1001 and float(rows[-1][0]) == 1.0  # stopTime 1, stepSize 1e-3


def test_run_to_stdout(capsys, lag):
    assert main(["fmu", "run", str(lag[2]), "--step-size", "0.1", "--stop-time", "0.2"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == "time,y" and len(out.splitlines()) == 4


def test_bad_inputs_exit_2_with_one_line(tmp_path, capsys, lag):
    bad = tmp_path / "corrupt.fmu"
    bad.write_bytes(b"garbage" * 100)
    one_line_error(capsys, 2, ["fmu", "info", str(bad)], r"corrupt\.fmu: not an FMU")
    one_line_error(capsys, 2, ["fmu", "run", str(bad), "--step-size", "0.1", "--stop-time", "1"],
                   r"not an FMU")
    plain = tmp_path / "plain.zip"
    with zipfile.ZipFile(plain, "w") as zf:
        zf.writestr("data.csv", "a,b\n")
    one_line_error(capsys, 2, ["fmu", "info", str(plain)], r"no modelDescription\.xml")
    one_line_error(capsys, 2, ["fmu", "run", str(lag[2]), "--start", "y_0=1"],
                   r"unknown variable 'y_0' \(did you mean 'y0'\?\)")
    one_line_error(capsys, 2, ["fmu", "run", str(lag[2]), "--start", "T"], r"expected NAME=VALUE")
    one_line_error(capsys, 2, ["fmu", "run", str(lag[2]), "--step-size", "0.3", "--stop-time", "1"],
                   r"not a whole number")
    one_line_error(capsys, 2, ["fmu", "info", str(tmp_path / "missing.fmu")], r"not found")


def test_model_exchange_only_exit_2(tmp_path, capsys, lag):
    me = tmp_path / "me.fmu"
    with zipfile.ZipFile(lag[2]) as zin, zipfile.ZipFile(me, "w") as zout:
        for n in zin.namelist():
            data = zin.read(n)
            if n == "modelDescription.xml":
                data = re.sub(rb"<CoSimulation[^>]*/>", b'<ModelExchange modelIdentifier="lag"/>', data)
            zout.writestr(n, data)
    one_line_error(capsys, 2, ["fmu", "run", str(me), "--step-size", "0.1", "--stop-time", "1"],
                   r"Model Exchange but no Co-Simulation")


def test_nan_run_exit_2_and_rows_up_to_the_stop(tmp_path, capsys):
    fmu = ensure_fmu(FMUS / "nan_after.fmu")
    out = tmp_path / "nan.csv"
    one_line_error(capsys, 2, ["fmu", "run", str(fmu), "--step-size", "0.1", "--stop-time", "1",
                               "-o", str(out)], r"non-finite value nan at t = 0\.3 s in fmu\.y")
    _, rows = read(out)
    assert [r[0] for r in rows] == ["0", "0.1", "0.2"]


def test_build_command(tmp_path, capsys):
    src = tmp_path / "lag"
    shutil.copytree(FMUS / "lag", src)
    assert main(["fmu", "build", str(src), "--json", "--werror"]) == 0
    built = json.loads(capsys.readouterr().out)["built"]
    assert built == [str(tmp_path / "lag.fmu"), str(tmp_path / "lag.fmi3.fmu")]
    out = tmp_path / "x" / "custom.fmu"
    assert main(["fmu", "build", str(src), "--fmi-version", "3", "-o", str(out)]) == 0
    assert out.is_file() and f"built {out}" in capsys.readouterr().err
    one_line_error(capsys, 2, ["fmu", "build", str(src), "-o", str(out)], r"single --fmi-version")
    one_line_error(capsys, 2, ["fmu", "build", str(tmp_path / "nothing")], r"not found")


def test_cell_formats_match_reference_csvs():
    assert format_value(True, "Boolean") == "true" and format_value(False, "Boolean") == "false"
    assert format_value(b"foo", "Binary") == "666f6f"
    assert format_value("Set me!", "String") == "Set me!"
    assert format_value(3, "Int32") == "3"
    assert format_value(0.1, "Float32") == "0.1"  # not 0.10000000149011612
    assert format_value(1.0, "Float64") == "1"
    assert format_value(19 * 0.1, "Float64") == "1.9000000000000001"
