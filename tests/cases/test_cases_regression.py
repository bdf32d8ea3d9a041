"""The regression: JUnit validity, HTML, baseline drift, local workers and a real Dask cluster."""

import json
from pathlib import Path

import pytest
from lxml import etree

from bench.cases import regression as rg
from bench.cli import main

XSD = Path(__file__).parent / "data" / "jenkins_junit.xsd"


def test_junit_and_html_and_baseline(mini_suite, tmp_path, capsys):
    junit, html, base = tmp_path / "r.xml", tmp_path / "r.html", tmp_path / "base.json"
    code = main(["regress", str(mini_suite), "--junit", str(junit), "--html", str(html),
                 "--update-baseline", str(base), "--no-record"])
    err = capsys.readouterr().err
    assert code in (0, 1), err
    schema = etree.XMLSchema(etree.parse(str(XSD)))
    doc = etree.parse(str(junit))
    assert schema.validate(doc), schema.error_log
    names = [tc.get("name") for tc in doc.iter("testcase")]
    # one testcase per case (expectation) and one per spec
    assert names.count("expectation") == 2 and any(n.endswith("overshoot_pct") for n in names)
    page = html.read_text()
    assert "roll_lqg" in page and "roll_pid" in page
    baseline = json.loads(base.read_text())
    assert set(baseline) == {"roll_lqg", "roll_pid"}
    assert baseline["roll_lqg"]["overshoot_pct"] >= 0
    # same plant again: no drift
    code2 = main(["regress", str(mini_suite), "--baseline", str(base), "--no-record", "--html", ""])
    assert "0 drift(s)" in capsys.readouterr().err
    assert code2 == code


def test_perturbed_plant_parameter_is_reported_as_drift(mini_suite, make_case, tmp_path, capsys):
    base = tmp_path / "base.json"
    main(["regress", str(mini_suite), "--update-baseline", str(base), "--no-record", "--html", ""])
    capsys.readouterr()
    make_case("roll_lqg", mini_suite / "roll_lqg.yaml",
              plant={"python": "quadrotor", "overrides": {"ixx_kg_m2": 0.0282}}, duration_s=3.0)
    code = main(["regress", str(mini_suite), "--baseline", str(base), "--no-record", "--html", ""])
    err = capsys.readouterr().err
    assert "drift" in err and "roll_lqg:" in err
    assert code == 1  # drift fails the regression even if the specs pass
    drifted = [line for line in err.splitlines() if line.startswith("drift")]
    assert drifted and all("roll_lqg" in line for line in drifted)


def test_local_workers_match_serial(mini_suite):
    paths = rg.find_cases(mini_suite)
    serial = rg.run_suite(paths, workers=1, record=False)
    parallel = rg.run_suite(paths, workers=2, record=False)
    assert [r.case for r in serial] == [r.case for r in parallel]
    for a, b in zip(serial, parallel):
        assert a.metrics == b.metrics  # same seed, same numbers, whichever process ran it


@pytest.mark.slow
def test_suite_through_real_dask_scheduler(mini_suite, dask_cluster, capsys):
    local = rg.run_suite(rg.find_cases(mini_suite), record=False)
    code = main(["regress", str(mini_suite), "--scheduler", dask_cluster, "--no-record", "--json",
                 "--html", ""])
    out = json.loads(capsys.readouterr().out)
    assert code in (0, 1)
    remote = {r["case"]: r for r in out["results"]}
    assert set(remote) == {"roll_lqg", "roll_pid"}
    for r in local:
        assert remote[r.case]["metrics"] == r.metrics
        assert remote[r.case]["verdict"] != "error"


# -- selecting, stopping, timing out, and only case files -----------------------------------------
def _ran(capsys) -> list[str]:
    return [line.split()[3] for line in capsys.readouterr().err.splitlines() if line.startswith("[")]


def test_only_case_files_count_and_others_are_skipped_in_one_line(mini_suite, capsys):
    root = Path(__file__).resolve().parents[2]
    (mini_suite / "ctrl.yaml").write_text((root / "controllers" / "roll_pid.yaml").read_text())
    (mini_suite / "vehicle.yaml").write_text("mass_kg: 1.8\n")
    (mini_suite / "card.yaml").write_text("kind: transfer_function\ninput: u\noutput: y\n"
                                          "num: [1]\nden: [1, 1]\n")
    (mini_suite / "broken.yaml").write_text("name: [unclosed\n")  # unreadable: reported, not skipped
    code = main(["regress", str(mini_suite), "--no-record", "--html", ""])
    err = capsys.readouterr().err
    for name, kind in (("ctrl", "controller"), ("vehicle", "vehicle"), ("card", "model")):
        assert f"skipped {mini_suite / name}.yaml: a {kind} file, not a case" in err
    assert "ERR broken" in err and "1/3 cases met their expectation" in err  # roll_pid: see below
    assert code == 2


def test_k_selects_cases_by_path_words(mini_suite, capsys):
    assert main(["regress", str(mini_suite), "-k", "lqg", "--no-record", "--html", ""]) == 0
    assert _ran(capsys) == ["roll_lqg"]
    main(["regress", str(mini_suite), "-k", "roll and not (lqg or nothing)", "--no-record", "--html", ""])
    assert _ran(capsys) == ["roll_pid"]
    assert main(["regress", str(mini_suite), "-k", "yaw", "--no-record", "--html", ""]) == 2
    assert "no case matches -k 'yaw'" in capsys.readouterr().err
    assert main(["regress", str(mini_suite), "-k", "roll and", "--no-record", "--html", ""]) == 2
    assert "expected a word at the end" in capsys.readouterr().err


def test_exitfirst_stops_at_the_first_unmet_expectation(mini_suite, capsys):
    # roll_lqg.yaml sorts first; make it the failing one
    case = mini_suite / "roll_lqg.yaml"
    case.write_text(case.read_text().replace("expect: pass", "expect: fail\nreason: test")
                    if "expect:" in case.read_text() else case.read_text() + "expect: fail\nreason: test\n")
    code = main(["regress", str(mini_suite), "-x", "--no-record", "--html", ""])
    err = capsys.readouterr().err
    assert code == 1 and "(-x): 1 case(s) not run" in err and "roll_pid" not in err.split("regression")[0]


def test_last_failed_reruns_only_the_failures(mini_suite, capsys):
    assert main(["regress", str(mini_suite), "--lf", "--no-record", "--html", ""]) == 1
    err = capsys.readouterr().err
    assert "no recorded failures" in err  # first run: everything
    assert main(["regress", str(mini_suite), "--last-failed", "--no-record", "--html", ""]) == 1
    assert _ran(capsys) == ["roll_pid"]  # the fixture's roll_pid expects a pass it cannot make
    case = mini_suite / "roll_pid.yaml"
    case.write_text(case.read_text().replace("expect: pass", "expect: fail"))  # its reason stays
    assert main(["regress", str(mini_suite), "--lf", "--no-record", "--html", ""]) == 0
    assert main(["regress", str(mini_suite), "--lf", "--no-record", "--html", ""]) == 0
    assert "no recorded failures" in capsys.readouterr().err


def test_per_case_timeout_is_an_error_naming_it(mini_suite, capsys):
    code = main(["regress", str(mini_suite), "--timeout", "0.05", "--no-record", "--html", "",
                 "--json"])
    out = capsys.readouterr()
    results = json.loads(out.out)["results"]
    assert code == 2
    assert all(r["verdict"] == "error" and "timed out: longer than the 0.05 s per case" in r["error"]
               for r in results)
