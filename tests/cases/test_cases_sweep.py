"""bench sweep: seeds reproduce, the Wilson interval, failing dispersions surface, Dask runs it."""

import json

import pytest
from scipy.stats import binomtest

from bench.cases import sweep as sw
from bench.cli import main


@pytest.mark.parametrize("k,n", [(0, 10), (8, 10), (10, 10), (37, 200), (199, 200)])
def test_wilson_interval_matches_scipy(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = sw.wilson_interval(k, n)
    assert lo == pytest.approx(ci.low, abs=1e-9) and hi == pytest.approx(ci.high, abs=1e-9)


def test_delay_is_drawn_on_the_tick_grid():
    import numpy as np

    rng = np.random.default_rng(1)
    for _ in range(50):
        v = sw.draw({"delay_s": sw.Dispersion(uniform=(0.04, 0.08))}, {"delay_s": 0.06}, rng, 1e-3)
        assert abs(v["delay_s"] * 1000 - round(v["delay_s"] * 1000)) < 1e-9
        assert 0.04 <= v["delay_s"] <= 0.08


def test_bad_dispersion_text_is_one_clear_error(mini_suite, capsys):
    code = main(["sweep", str(mini_suite / "roll_lqg.yaml"), "--samples", "2", "--disperse",
                 "ixx=uniformish:2"])
    assert code == 2 and "--disperse" in capsys.readouterr().err
    code = main(["sweep", str(mini_suite / "roll_lqg.yaml"), "--samples", "2", "--disperse",
                 "ixx=uniform_rel:0.1"])
    assert code == 2 and "did you mean 'ixx_kg_m2'" in capsys.readouterr().err


def test_same_seed_same_samples_and_failing_dispersion_in_worst(mini_suite):
    case = mini_suite / "roll_lqg.yaml"
    a = sw.sweep(case, samples=4, seed=7)
    b = sw.sweep(case, samples=4, seed=7)
    c = sw.sweep(case, samples=4, seed=8)
    assert [r["parameters"] for r in a.worst] == [r["parameters"] for r in b.worst]
    assert [r["metrics"] for r in a.worst] == [r["metrics"] for r in b.worst]
    assert {r["seed"] for r in a.worst} != {r["seed"] for r in c.worst}
    # delays of 150-200 ms destabilise a design made for 60 ms: those samples must fail and rank worst
    bad = sw.sweep(case, samples=6, seed=7, worst=3,
                   extra={"delay_s": sw.Dispersion(uniform=(0.15, 0.2))})
    assert bad.passed < bad.samples
    assert bad.worst[0]["verdict"] == "fail" and bad.worst[0]["parameters"]["delay_s"] >= 0.15
    assert bad.interval[0] <= bad.probability <= bad.interval[1]
    # the worst sample re-runs alone from its seed with the same verdict and metrics
    res, values = sw.replay(case, bad.worst[0]["seed"], extra={"delay_s": sw.Dispersion(uniform=(0.15, 0.2))})
    assert values == bad.worst[0]["parameters"]
    assert res.verdict == "fail"


def test_sweep_exit_code_follows_the_pass_probability(mini_suite, capsys):
    """``bench sweep`` and ``--replay`` exit 1 when samples fail (they once always exited 0)."""
    case = str(mini_suite / "roll_lqg.yaml")
    bad = ["--disperse", "delay_s=uniform:0.15:0.2"]  # destabilises every sample
    code = main(["sweep", case, "--samples", "3", *bad, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["passed"] < 3 and out["verdict"] == "fail" and code == 1
    assert main(["sweep", case, "--samples", "3", *bad, "--min-pass-probability", "0"]) == 0
    assert "PASS: pass fraction" in capsys.readouterr().err
    seed = out["worst"][0]["seed"]
    assert main(["sweep", case, *bad, "--replay", str(seed)]) == 1  # the failing sample, alone
    good = ["--disperse", "delay_s=uniform:0.06:0.06"]
    assert main(["sweep", case, "--samples", "2", *good, "--disperse", "ixx_kg_m2=uniform_rel:0.01",
                 "--disperse", "iyy_kg_m2=uniform_rel:0.01"]) == 0
    assert main(["sweep", case, "--samples", "2", "--min-pass-probability", "1.5"]) == 2


@pytest.mark.slow
def test_sweep_through_real_dask_scheduler(mini_suite, dask_cluster, capsys):
    case = str(mini_suite / "roll_lqg.yaml")
    local = sw.sweep(case, samples=4, seed=3)
    code = main(["sweep", case, "--samples", "4", "--seed", "3", "--scheduler", dask_cluster, "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == (0 if local.passed == local.samples else 1)
    assert out["passed"] == local.passed
    assert [r["parameters"] for r in out["worst"]] == [r["parameters"] for r in local.worst]
