"""bench run: the headline case end to end, expectations, variants, paper comparisons."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench.cases.regression import paper_comparisons
from bench.cases.result import CaseResult
from bench.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_headline_roll_lqg_passes_and_records(tmp_path):
    """`bench run testcases/roll_lqg.yaml` in a fresh process: Table 5 roll row met, log written."""
    out = tmp_path / "result.json"
    proc = subprocess.run([sys.executable, "-m", "bench.cli", "run", "testcases/roll_lqg.yaml", "--json",
                           "-o", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["verdict"] == "pass" and res["ok"]
    specs = {s["metric"]: s for s in res["specs"]}
    assert specs["settling_time_s"]["value"] <= 1.0
    assert specs["overshoot_pct"]["value"] < 5.0
    assert specs["control_effort"]["value"] < 0.3
    assert json.loads(out.read_text()) == res
    from bench.signals import load_signals

    sig = load_signals(res["record"], ["/plant/attitude:phi", "/controller:cmd"])
    t, phi = sig["/plant/attitude:phi"]
    assert t[-1] == pytest.approx(6.0) and abs(phi[-1] - 0.1745) < 0.02
    assert len(sig["/controller:cmd"][0]) == 601  # 100 Hz controller over 6 s


def test_expect_fail_passes_while_specs_fail_and_an_unexpected_pass_fails(make_case, tmp_path, capsys):
    failing = make_case("roll_pid", tmp_path / "roll_pid.yaml", plant={"python": "quadrotor"},
                        duration_s=3.0)
    assert main(["run", str(failing), "--no-record"]) == 0
    assert "expected fail" in capsys.readouterr().err
    # the passing headline design declared as expected to fail: the expectation breaks -> exit 1
    wrong = make_case("roll_lqg", tmp_path / "roll_lqg.yaml", plant={"python": "quadrotor"},
                      duration_s=3.0, expect="fail", reason="kept as a guard")
    assert main(["run", str(wrong), "--no-record"]) == 1
    # expect: fail without a reason is refused with the file and line
    bad = make_case("roll_lqg", tmp_path / "noreason.yaml", expect="fail")
    assert main(["run", str(bad), "--check"]) == 2
    err = capsys.readouterr().err
    assert "noreason.yaml" in err and "reason" in err


def test_variants_report_the_simplified_plants(make_case, tmp_path):
    from bench.cases.runner import run_case

    case = make_case("roll_leadlag_models", tmp_path / "m.yaml", duration_s=4.0)
    res = run_case(case, record=False, write_json=False)
    assert set(res.variants) == {"no_delay", "no_delay_no_motor"}
    for v in res.variants.values():
        assert v["nrmse_vs_main"] > 0.01  # the simplified plants do not reproduce the detailed one
    # without the delay the compensator does not show the delayed plant's overshoot
    assert res.variants["no_delay"]["events"][0]["overshoot_pct"] < res.metrics["overshoot_pct"]


def _result(case, **metrics):
    return CaseResult(case=case, file="", verdict="pass", ok=True, metrics=metrics)


def test_paper_comparisons_report_agreement_and_disagreement():
    rs = [_result("roll_pid", overshoot_pct=20, effort_variation=5),
          _result("roll_lqg", overshoot_pct=3, effort_variation=6),
          _result("altitude_lqg", effort_variation=1, control_effort=0.05, settling_time_s=2.0),
          _result("altitude_leadlag", effort_variation=2, control_effort=0.2, settling_time_s=2.2)]
    by = {c.claim: c for c in paper_comparisons(rs)}
    assert by["LQG has the smallest roll overshoot (Fig. 44)"].agrees is True
    assert by["LQG has the smoothest roll effort (Fig. 44)"].agrees is False
    assert by["LQG altitude effort is smoother than lead-lag (Fig. 46)"].agrees is True
    assert by["similar altitude settling time (Fig. 46)"].agrees is True


def test_controller_for_another_axis_is_refused(make_case, tmp_path, capsys):
    case = make_case("altitude_lqg", tmp_path / "alt.yaml", plant={"python": "quadrotor"})
    text = case.read_text().replace("controllers/altitude_lqg.yaml", "controllers/roll_lqg.yaml")
    case.write_text(text)
    assert main(["run", str(case), "--check"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "designed for the roll axis" in err and "alt.yaml" in err


def test_a_file_of_another_kind_is_named(capsys):
    """A controller file given to `bench run` says it looks like a controller file."""
    assert main(["run", str(ROOT / "controllers" / "roll_lqg.yaml"), "--check"]) == 2
    err = capsys.readouterr().err
    assert "every key is a key of a controller file" in err
