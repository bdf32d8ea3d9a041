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
