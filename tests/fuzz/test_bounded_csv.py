"""CSV cells out of range: a ``1e308`` cell never gives a traceback, a hang or a made-up delay.

What it guards against: a ``1e308`` cell once gave 4 tracebacks across the identify commands,
``bench identify delay`` hung past 25 s (LAPACK on overflowed columns), and once reported a delay of
0 with exit 0.
"""

import pytest
from fuzz_harness import assert_clean_error
from fuzz_inputs import step_record_text

DELAY = ["identify", "delay", "--input", "cmd", "--output", "y", "--data"]


def _with_cell(text: str, row: int, col: int, value: str) -> str:
    lines = text.splitlines()
    cells = lines[row].split(",")
    cells[col] = value
    lines[row] = ",".join(cells)
    return "\n".join(lines) + "\n"


def test_clean_record_gives_the_60ms_delay(bench, tmp_path):
    p = tmp_path / "step.csv"
    p.write_text(step_record_text())
    out = bench([*DELAY, p, "--json"])
    assert out.code == 0, out
    import json

    assert json.loads(out.stdout)["delay_s"] == pytest.approx(0.06, abs=0.003)


@pytest.mark.parametrize("col, name", [(0, "time"), (1, "cmd"), (2, "y")])
@pytest.mark.parametrize("value", ["1e308", "-1e308", "1e200", "1e400", "nan"])
def test_huge_or_non_finite_cell_is_refused_at_its_line(bench, tmp_path, col, name, value):
    p = tmp_path / "bad.csv"
    p.write_text(_with_cell(step_record_text(), 700, col, value))
    line = assert_clean_error(bench([*DELAY, p]), names=p)
    assert f"{p}:701: column '{name}': expected a finite number within" in line


@pytest.mark.parametrize("col", [1, 2])
def test_spike_within_range_is_not_reported_as_a_delay(bench, tmp_path, col):
    # a finite but absurd sample: the fit explains nothing (or hits the search limit), so no
    # delay is reported rather than 0 or 0.5 s with exit 0
    p = tmp_path / "spike.csv"
    p.write_text(_with_cell(step_record_text(), 700, col, "1e8"))
    line = assert_clean_error(bench([*DELAY, p]), names=p)
    assert "delay not identified" in line


@pytest.mark.parametrize("command", [
    ["identify", "motor", "--data", "{p}"],
    ["identify", "thrust", "--data", "{p}", "--command", "cmd", "--speed", "y", "--thrust", "y"],
    ["identify", "pendulum", "--data", "{p}", "--length", "cmd", "--period", "y", "--mass", "1.8"],
    ["identify", "period", "--data", "{p}", "--angle", "y"],
])
def test_every_identify_command_refuses_a_1e308_cell(bench, tmp_path, command):
    p = tmp_path / "bad.csv"
    p.write_text(_with_cell(step_record_text(), 10, 2, "1e308"))
    out = bench([str(a).replace("{p}", str(p)) for a in command])
    line = assert_clean_error(out)
    assert "1e308" in line or "expected" in line
