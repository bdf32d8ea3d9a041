"""The user's folder is the workspace, and logs stay inside the log folder."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from bench.cli import main
from bench.resources import shipped
from bench.workspace import init_workspace, log_file, resolve, spec_table_file

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def ws(tmp_path, monkeypatch):
    """A starter workspace as the current directory, logging to its own ./logs."""
    init_workspace(tmp_path / "ws")
    monkeypatch.chdir(tmp_path / "ws")
    monkeypatch.delenv("BENCH_LOG_DIR", raising=False)
    return tmp_path / "ws"


def _one_line(capsys, argv, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in err, err
    return err


def test_paths_resolve_from_the_case_file(tmp_path):
    case = tmp_path / "a" / "b" / "case.yaml"
    assert resolve("../ctrl.yaml", case) == tmp_path / "a" / "ctrl.yaml"
    assert resolve("/abs/x.fmu", case) == Path("/abs/x.fmu")


def test_spec_table_is_the_nearest_one_up_from_the_case_else_the_shipped_one(tmp_path):
    (tmp_path / ".git").mkdir()  # the walk stops at the repository's top
    deep = tmp_path / "proj" / "cases" / "roll"
    deep.mkdir(parents=True)
    assert spec_table_file(deep / "c.yaml") == shipped("testcases/specs.yaml")
    (tmp_path / "proj" / "specs.yaml").write_text("rows: {}\n")
    assert spec_table_file(deep / "c.yaml") == tmp_path / "proj" / "specs.yaml"
    (deep / "specs.yaml").write_text("rows: {}\n")
    assert spec_table_file(deep / "c.yaml") == deep / "specs.yaml"


def test_the_workspace_runs_and_logs_in_its_own_logs_folder(ws, capsys):
    assert main(["run", "cases/roll_lqg.yaml", "--no-record"]) == 0
    assert (ws / "logs" / "roll_lqg.json").is_file()
    assert main(["run", "cases/altitude_lqg.yaml", "--log-dir", "elsewhere"]) == 0
    assert (ws / "elsewhere" / "altitude_lqg.mcap").is_file()
    assert not (ws / "logs" / "altitude_lqg.mcap").exists()


def test_log_names_follow_the_case_file_not_its_name(ws, capsys):
    text = (ws / "cases" / "roll_lqg.yaml").read_text()
    (ws / "cases" / "roll_copy.yaml").write_text(text)  # same name: roll_lqg
    assert main(["run", "cases/roll_lqg.yaml"]) == 0
    assert main(["run", "cases/roll_copy.yaml"]) == 0
    assert (ws / "logs" / "roll_lqg.mcap").is_file() and (ws / "logs" / "roll_copy.mcap").is_file()
    assert log_file("x/y/roll_copy.yaml", ".mcap") == ws / "logs" / "roll_copy.mcap"


def test_regress_refuses_two_cases_writing_one_log(ws, capsys):
    sub = ws / "cases" / "more"
    sub.mkdir()
    (sub / "roll_lqg.yaml").write_text((ws / "cases" / "roll_lqg.yaml").read_text()
                                       .replace("../controllers", "../../controllers")
                                       .replace("../vehicle.yaml", "../../vehicle.yaml"))
    err = _one_line(capsys, ["regress", "cases/"], "cases/more/roll_lqg.yaml", "cases/roll_lqg.yaml",
                    "roll_lqg.mcap")
    assert "would both write" in err
    assert not (ws / "logs").exists()  # refused before anything ran


def test_junit_rows_name_the_case_file(ws, capsys):
    (ws / "cases" / "roll_copy.yaml").write_text((ws / "cases" / "roll_lqg.yaml").read_text())
    for f in ("pitch_lqg", "yaw_lqg", "altitude_lqg"):
        (ws / "cases" / f"{f}.yaml").unlink()
    assert main(["regress", "cases/", "--junit", "j.xml", "--no-record"]) == 0
    classes = {tc.get("classname") for tc in ET.parse(ws / "j.xml").iter("testcase")}
    assert classes == {"cases.roll_lqg", "cases.roll_copy"}
    assert (ws / "logs" / "regression.html").is_file()


@pytest.mark.parametrize("record", ["../../../tmp/x", "/tmp/x.mcap", "sub/x.mcap", ".hidden", "a b"])
def test_a_record_name_cannot_leave_the_log_folder(ws, capsys, record):
    case = ws / "cases" / "roll_lqg.yaml"
    case.write_text(case.read_text() + f"record: \"{record}\"\n")
    assert main(["run", "cases/roll_lqg.yaml", "--check"]) == 2
    err = capsys.readouterr().err
    assert "cases/roll_lqg.yaml:23: record:" in err and "plain file name" in err and "Traceback" not in err


def test_a_case_name_is_not_a_path(ws, tmp_path, capsys):
    """``name: ../../../tmp/x`` used to become the log path; now the log follows the file name."""
    case = ws / "cases" / "roll_lqg.yaml"
    case.write_text(case.read_text().replace("name: roll_lqg", "name: ../../escaped"))
    assert main(["run", "cases/roll_lqg.yaml"]) == 0
    assert (ws / "logs" / "roll_lqg.mcap").is_file()
    assert not list(tmp_path.rglob("escaped*"))


def test_init_refuses_a_folder_with_files(tmp_path, capsys):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "mine.txt").write_text("keep me")
    _one_line(capsys, ["init", str(tmp_path / "full")], "empty folder")
    assert [p.name for p in (tmp_path / "full").iterdir()] == ["mine.txt"]


def test_the_repository_cases_resolve_their_files_from_their_own_folder():
    """The shipped cases use ../controllers and ../fmus: copied with their neighbours, they work."""
    from bench.cases.schema import load_case

    for f in sorted((ROOT / "testcases").glob("*.yaml")):
        if f.name == "specs.yaml":
            continue
        case = load_case(f)
        assert resolve(case.controller, f).is_file(), f
        for inner in case.inner.values():
            assert resolve(inner, f).is_file(), f
