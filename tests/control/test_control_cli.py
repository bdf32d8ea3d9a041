"""``bench design CONTROLLER.yaml [--json] [--delay]``: output contract and error lines."""

import json
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from bench.vehicle import VehicleParams


@pytest.fixture
def bench(capsys):
    """Run the CLI in-process (``bench.cli.main``): exit code, stdout, stderr."""
    from bench.cli import main

    def run(*args):
        code = main(list(args))
        out = capsys.readouterr()
        return SimpleNamespace(returncode=code, stdout=out.out, stderr=out.err)

    return run


@pytest.fixture
def roll_lqg(bench):
    out = bench("design", "controllers/roll_lqg.yaml", "--json", "--delay", "0.06")
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout), out.stderr


def _poles(ps):
    return np.array([complex(p["re"], p["im"]) for p in ps])


def test_gains_and_poles_against_scipy(roll_lqg):
    rep, _ = roll_lqg
    v = VehicleParams()
    K, w = v.axis_gain("roll"), v.motor_cutoff_rad_s
    A = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, -w, 0], [-1, 0, 0, 0]], float)
    B = np.array([[0], [0], [K], [0]], float)
    P = solve_continuous_are(A, B, np.diag([80, 0, 0, 3000.0]), np.array([[1000.0]]))
    Kx = (B.T @ P / 1000.0).ravel()
    assert rep["gains"]["K"] == pytest.approx(Kx, rel=1e-6)
    cl = np.sort_complex(_poles(rep["closed_loop_poles"]))
    assert cl == pytest.approx(np.sort_complex(np.linalg.eigvals(A - B @ Kx[None, :])), rel=1e-6)
    assert np.sort_complex(_poles(rep["kalman_poles"])) == pytest.approx(
        np.sort_complex(_poles(rep["kalman_poles_discrete"])), rel=0.015)
    assert rep["gains"]["predict_steps"] == 6  # 60 ms at 100 Hz


def test_margins_and_delay_analysis(roll_lqg):
    rep, human = roll_lqg
    m = rep["margins"]
    assert m["phase_margin_deg"] > 45  # LQ loop without delay
    d = rep["delay"]
    assert d["delay_s"] == 0.06 and d["pade_order"] == 2
    assert d["stable"] is True
    assert d["margins"]["phase_margin_deg"] < m["phase_margin_deg"]  # the delay eats phase
    # 4 plant/servo + 3 estimator + 2 Padé states
    assert len(d["closed_loop_poles"]) == 9
    assert "Padé" in human and "closed-loop poles" in human


def test_json_only_on_stdout_and_output_file(tmp_path, bench):
    out_file = tmp_path / "design.json"
    out = bench("design", "controllers/yaw_leadlag.yaml", "-o", str(out_file))
    assert out.returncode == 0 and out.stdout == ""
    rep = json.loads(out_file.read_text())
    assert rep["type"] == "leadlag" and rep["kalman_poles"] is None
    assert all(p["re"] < 0 for p in rep["closed_loop_poles"])


def test_pid_with_delay_is_reported_unstable(bench):
    """The Table 6 PID on the eq. (28) model with 60 ms (Padé 2) is unstable: a finding."""
    out = bench("design", "controllers/roll_pid.yaml", "--json", "--delay", "0.06")
    rep = json.loads(out.stdout)
    assert rep["delay"]["stable"] is False
    assert "UNSTABLE" in out.stderr


@pytest.mark.parametrize("args,needle", [
    (("design", "controllers/nope.yaml"), "file not found"),
    (("design",), "expected CONTROLLER.yaml or --paper-tables"),
    (("design", "controllers/roll_lqg.yaml", "--paper-tables"), "not both"),
    (("design", "controllers/roll_lqg.yaml", "--delay", "-1"), "--delay"),
])
def test_errors_are_one_line_exit_2(args, needle, bench):
    out = bench(*args)
    assert out.returncode == 2
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bench: error:") and needle in lines[0]
    assert "Traceback" not in out.stderr
