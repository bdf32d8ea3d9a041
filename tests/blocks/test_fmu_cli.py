"""``bench fmu info/run/build``: output formats and exit codes (0 ok, 2 one-line errors)."""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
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


# -- bench fmu as an FMPy alternative -----------------------------------------------------------
INPUTS = "time,u\n0,0\n0.2,1\n0.2,-1\n0.5,2\n0.55,2\n0.9,-0.5\n"


@pytest.fixture(scope="module")
def feedthrough():
    return {2: ensure_fmu(FMUS / "feedthrough.fmu"), 3: ensure_fmu(FMUS / "feedthrough.fmi3.fmu")}


def test_input_signals_follow_fmpys_interpolation(tmp_path, feedthrough):
    from fmpy.simulation import Input
    from fmpy.util import read_csv

    from bench.blocks.fmu_input import read_input_csv
    from bench.fmi import open_fmu

    path = tmp_path / "in.csv"
    path.write_text(INPUTS)
    with open_fmu(feedthrough[2]) as archive:
        ours = read_input_csv(path, archive)
    theirs = read_csv(str(path))
    table = np.array([theirs["u"]])
    times = np.concatenate([np.linspace(-0.1, 1.1, 241), [0.2, 0.5, 0.55, 0.9, 3 * 0.1]])
    expected = [Input.interpolate(t, theirs["time"], table, discrete=False, after_event=True)[0][0]
                for t in times]
    np.testing.assert_allclose(ours.at(times)[:, 0], expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("version", [2, 3])
def test_input_file_drives_the_fmu_as_fmpy_does(tmp_path, capsys, feedthrough, version):
    import fmpy
    import fmpy.simulation
    import fmpy.util

    path = tmp_path / "in.csv"
    path.write_text(INPUTS)
    out = tmp_path / "out.csv"
    assert main(["fmu", "run", str(feedthrough[version]), "--step-size", "0.05", "--stop-time", "1",
                 "--input-file", str(path), "--start-values", "gain=3", "-o", str(out)]) == 0
    header, rows = read(out)
    assert header == ["time", "y", "integral"]
    t = np.array([float(r[0]) for r in rows])
    y = np.array([float(r[1]) for r in rows])
    signals = fmpy.util.read_csv(str(path))
    u = [fmpy.simulation.Input.interpolate(ti, signals["time"], np.array([signals["u"]]),
                                           after_event=True)[0][0] for ti in t]
    np.testing.assert_allclose(y, 3 * np.array(u), atol=1e-12)  # direct feedthrough: inputs at t
    ref = fmpy.simulate_fmu(str(feedthrough[version]), step_size=0.05, stop_time=1.0,
                            output_interval=0.05, start_values={"gain": 3.0},
                            input=fmpy.util.read_csv(str(path)), output=["integral"])
    np.testing.assert_allclose([float(r[2]) for r in rows], ref["integral"], rtol=0, atol=1e-12)


def test_input_file_errors_name_file_and_line(tmp_path, capsys, feedthrough):
    cases = {"time,uu\n0,1\n": r"in\.csv:1: column 'uu' is not a variable of the FMU \(did you mean 'u'\?\)",
             "time,gain\n0,1\n": r"column 'gain' is a parameter variable, not an input",
             "time,u\n0,1\n0.1,abc\n": r"in\.csv:3: expected a number, got 'abc'",
             "time,u\n0,1\n0.1,inf\n": r"in\.csv:3: non-finite value 'inf'",
             "time,u\n0.5,1\n0.1,2\n": r"in\.csv:3: time 0\.1 is before the previous row's 0\.5 s",
             "t,u\n0,1\n": r"in\.csv:1: the first column must be 'time'",
             "time,u\n0,1,2\n": r"in\.csv:2: 3 cells, expected 2",
             "time,u\n": r"in\.csv: no rows after the header"}
    for text, pattern in cases.items():
        path = tmp_path / "in.csv"
        path.write_text(text)
        one_line_error(capsys, 2, ["fmu", "run", str(feedthrough[2]), "--input-file", str(path),
                                   "--step-size", "0.1", "--stop-time", "1"], pattern)


def test_output_variables_and_interval(tmp_path, capsys, lag):
    out = tmp_path / "o.csv"
    assert main(["fmu", "run", str(lag[3]), "--step-size", "0.01", "--stop-time", "0.55",
                 "--start", "u=1", "--output-variables", "y,T", "--output-variables", "u",
                 "--output-interval", "0.1", "-o", str(out)]) == 0
    header, rows = read(out)
    assert header == ["time", "y", "T", "u"]
    assert [r[0] for r in rows] == ["0", "0.1", "0.2", "0.3", "0.4", "0.5", "0.55"]  # + the last tick
    assert all(r[2] == "0.1" and r[3] == "1" for r in rows)
    assert float(rows[-1][1]) == pytest.approx(1 - math.exp(-5.5), abs=1e-9)
    capsys.readouterr()
    one_line_error(capsys, 2, ["fmu", "run", str(lag[2]), "--output-variables", "yy"],
                   r"has no variable 'yy' \(did you mean 'y'\?\)")
    one_line_error(capsys, 2, ["fmu", "run", str(lag[2]), "--step-size", "0.01",
                               "--output-interval", "0.015"], r"whole multiple of the step 0\.01 s")


def test_json_is_alone_on_stdout_with_or_without_output(tmp_path, capsys, lag):
    assert main(["fmu", "run", str(lag[2]), "--json"]) == 0
    out = capsys.readouterr()
    summary = json.loads(out.out)  # nothing but the JSON
    assert summary["output"] is None and summary["rows"] == 1001 and out.err == ""
    csv_path = tmp_path / "o.csv"
    assert main(["fmu", "run", str(lag[2]), "--json", "-o", str(csv_path)]) == 0
    assert json.loads(capsys.readouterr().out)["output"] == str(csv_path)
    assert len(read(csv_path)[1]) == 1001


def test_validate(tmp_path, capsys, lag):
    assert main(["fmu", "validate", str(lag[2])]) == 0
    assert capsys.readouterr().err.strip().endswith("lag.fmu: valid")
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(lag[2]) as zin, zipfile.ZipFile(bad, "w") as zout:
        for n in zin.namelist():
            data = zin.read(n)
            if n == "modelDescription.xml":
                data = (data.replace(b'stepSize="0.001"', b'stepSize="-1"')
                        .replace(b'dependencies=""', b'dependencies="42"')
                        .replace(b'causality="input"', b'causality="inptu"'))
            if not n.startswith("binaries/"):
                zout.writestr(n, data)
    assert main(["fmu", "validate", str(bad)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[0].endswith("bad.fmu: 3 problems")
    assert any("The value 'inptu' is not an element of the set" in e for e in err)  # fmpy's schema check
    assert any("DefaultExperiment stepSize=-1 must be > 0" in e for e in err)
    assert any("<Unknown index='2'> refers to '42', not a variable index (1..5)" in e for e in err)
    assert main(["fmu", "validate", str(bad), "--json"]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["valid"] is False and len(d["problems"]) == 3
    nobin = tmp_path / "nobin.fmu"
    with zipfile.ZipFile(lag[3]) as zin, zipfile.ZipFile(nobin, "w") as zout:
        for n in zin.namelist():
            if not n.startswith("binaries/"):
                zout.writestr(n, zin.read(n))
    assert main(["fmu", "validate", str(nobin), "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["problems"] == [
        "no binary for this platform: binaries/x86_64-linux/lag.so is missing (no binaries)"]
    one_line_error(capsys, 2, ["fmu", "validate", str(tmp_path / "none.fmu")], r"not found")
