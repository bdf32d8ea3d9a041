"""The controllers close the loop on the nonlinear quadrotor FMU (through the test-case runner).

Only the controllers that the Padé analysis finds stable with the paper's delays are expected to
converge; the Table 6/7 PIDs and the 3-weight LQRs with 60 ms are findings, checked in
test_control_loops.py.
"""

import pytest

from bench.cases.runner import run_case

STABLE = ["roll_lqg", "pitch_lqg", "yaw_lqg", "roll_leadlag", "yaw_leadlag", "altitude_lqg",
          "altitude_leadlag"]


@pytest.mark.slow
@pytest.mark.parametrize("name", STABLE)
def test_closes_the_loop_on_the_fmu(name):
    res = run_case(f"testcases/{name}.yaml", record=False, write_json=False)
    m = res.metrics
    assert m["settled"], (name, m)
    assert m["settling_time_s"] < 3.0
    assert m["control_effort"] < 0.3
    if name in ("roll_lqg", "pitch_lqg"):  # the headline: Table 5 roll row on the FMU
        assert res.verdict == "pass", res.specs
