"""``bench plant linearize``: numerical linearisation of both plants reproduces eq. (28)-(31)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bench.cli import main
from bench.plants.linearize import linearize, siso_minimal
from bench.vehicle import load_vehicle

PAPER = {"roll": 2687.0, "pitch": 2687.0, "yaw": 220.6, "altitude": -313.5}


def _check(axes: list[dict]) -> None:
    assert [a["axis"] for a in axes] == list(PAPER)
    for a in axes:
        assert a["gain"] == pytest.approx(PAPER[a["axis"]], rel=0.01), a["axis"]
        poles = sorted(complex(p["re"], p["im"]).real for p in a["poles"])
        assert len(poles) == 3
        assert poles[0] == pytest.approx(-15.36, rel=1e-6)  # the motor pole
        assert poles[1:] == pytest.approx([0.0, 0.0], abs=1e-6)  # the double integrator


def test_cli_linearize_python_json(capsys):
    assert main(["plant", "linearize", "python", "--json"]) == 0
    out = capsys.readouterr()
    _check(json.loads(out.out)["axes"])


def test_cli_linearize_fmu_json(quadrotor_fmu, capsys):
    assert main(["plant", "linearize", str(quadrotor_fmu), "--json"]) == 0
    _check(json.loads(capsys.readouterr().out)["axes"])


def test_cli_table_goes_to_stderr_and_json_to_file(tmp_path, capsys):
    out = tmp_path / "lin.json"
    assert main(["plant", "linearize", "python", "-o", str(out)]) == 0
    cap = capsys.readouterr()
    assert cap.out == ""
    assert "roll" in cap.err and "-15.36" in cap.err
    _check(json.loads(out.read_text())["axes"])


def test_linearisation_follows_parameter_changes(quadrotor_fmu):
    over = {"mass_kg": 2.5, "ixx_kg_m2": 0.03, "motor_cutoff_rad_s": 20.0}
    v = load_vehicle(overrides=over)
    for target in ("python", str(quadrotor_fmu)):
        lin = linearize(target, overrides=over)
        for axis in ("roll", "altitude"):
            assert lin.axis(axis).gain == pytest.approx(v.axis_gain(axis), rel=1e-6)
            assert min(p.real for p in lin.axis(axis).poles) == pytest.approx(-20.0, rel=1e-6)


def test_cli_bad_override_is_one_line(capsys):
    assert main(["plant", "linearize", "python", "--set", "ixx_kg_m2=-1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("bench: error: overrides: ixx_kg_m2: expected a number >= 1e-08 and <= 10000 "
                   "kg m2, got -1.0")
    assert main(["plant", "linearize", "nothere.fmu"]) == 2
    assert "nothere.fmu: FMU not found" in capsys.readouterr().err


def test_minimal_realisation_removes_hidden_modes():
    # a 3rd-order system with one uncontrollable and one unobservable mode -> first order
    A = np.diag([-1.0, -2.0, -3.0])
    b = np.array([1.0, 0.0, 1.0])
    c = np.array([1.0, 1.0, 0.0])
    Am, bm, cm = siso_minimal(A, b, c)
    assert Am.shape == (1, 1) and Am[0, 0] == pytest.approx(-1.0)
    assert float(cm @ bm) == pytest.approx(1.0)
