"""``bench design --paper-tables`` against an independent scipy Riccati computation.

The independent side uses scipy.linalg.solve_continuous_are directly (no python-control, no
bench code) on the models as printed in eq. (28)-(31) and (18)-(19).  Each row's verdict is
asserted whichever way it falls.
"""

import json

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from bench.control.paper_tables import _p, match, paper_tables

W = 15.36


def lqr_poles(A, B, Q, R):
    P = solve_continuous_are(A, B, np.diag(Q), np.atleast_2d(R))
    K = np.linalg.solve(np.atleast_2d(R), B.T @ P)
    return np.linalg.eigvals(A - B @ K)


def kalman_poles(K, Qw, R, C):
    A = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -W]], float)
    G = np.array([[0], [0], [K]], float)
    C = np.asarray(C, float)
    Rm = np.diag(R)
    P = solve_continuous_are(A.T, C.T, G @ G.T * Qw, Rm)
    L = P @ C.T @ np.linalg.inv(Rm)
    return np.linalg.eigvals(A - L @ C)


def servo(A, B):
    n = A.shape[0]
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = A
    Aa[n, 0] = -1.0
    return Aa, np.vstack([B, [[0.0]]])


def motor(K):
    return np.array([[0, 1, 0], [0, 0, 1], [0, 0, -W]], float), np.array([[0], [0], [K]], float)


def dbl(b):
    return np.array([[0, 1], [0, 0]], float), np.array([[0], [b]], float)


INDEPENDENT = [
    kalman_poles(2687, 1e-2, [2.5e-4, 5e-2], [[1, 0, 0], [0, 1, 0]]),
    kalman_poles(220.6, 1e-2, [2.5e-4, 5e-2], [[1, 0, 0], [0, 1, 0]]),
    kalman_poles(-313.5, 3e-3, [3.385e-5, 0.505], [[1, 0, 0], [0, 0, 1]]),
    lqr_poles(*servo(*dbl(2687 / W)), [30, 0, 800], 1000),
    lqr_poles(*servo(*motor(2687)), [80, 0, 0, 3000], 1000),
    lqr_poles(*servo(*dbl(220.6 / W)), [40, 0, 800], 1000),
    lqr_poles(*servo(*motor(220.6)), [40, 0, 0, 3000], 1000),
    lqr_poles(*dbl(9.81), [10, 8], 1000),
    lqr_poles(*servo(*dbl(9.81)), [13, 0, 10], 1000),
]

# (table, row, verdict): the verdicts as they fall (Table 9 does not reproduce as printed)
VERDICTS = [(3, "Roll and Pitch", True), (3, "Yaw", True), (4, "Altitude", True),
            (8, "LQG", True), (8, "LQR", True), (9, "LQG", False), (9, "LQR", False),
            (10, "LQG without integrator", True), (10, "LQG with integrator", True)]


@pytest.fixture(scope="module")
def rows():
    return paper_tables()


def test_nine_rows_in_order(rows):
    assert [(r.table, r.row) for r in rows] == [(t, r) for t, r, _ in VERDICTS]


@pytest.mark.parametrize("i", range(9))
def test_computed_poles_match_independent_riccati(rows, i):
    computed = np.array([complex(p["re"], p["im"]) for p in rows[i].computed])
    ref = np.sort_complex(INDEPENDENT[i])
    assert computed.size == ref.size
    for z in ref:
        assert np.min(np.abs(computed - z)) < 1e-6 * max(1.0, abs(z))


@pytest.mark.parametrize("i", range(9))
def test_verdict(rows, i):
    table, row, verdict = VERDICTS[i]
    r = rows[i]
    assert r.reproduced is verdict, r.note
    # the verdict also follows from the independent poles and the published print
    ok, _ = match(_p_digits(r), INDEPENDENT[i])
    assert ok is verdict


def _p_digits(r):
    """Published poles with their printed digits, re-parsed from the source table text."""
    from bench.control.paper_tables import SPECS

    for table, label, _, _, printed, _, _ in SPECS:
        if table == r.table and label == r.row:
            return _p(printed)
    raise AssertionError(r.row)


def test_table9_note_names_the_input_that_reproduces_it(rows):
    for r in rows[5:7]:
        assert "integral weight of 100" in r.note and "match the print" in r.note
    # and that alternative really does reproduce the print (independent Riccati)
    alt3 = lqr_poles(*servo(*dbl(220.6 / W)), [40, 0, 100], 1000)
    alt4 = lqr_poles(*servo(*motor(220.6)), [40, 0, 0, 100], 1000)
    assert match(_p("-1.1 +- 1.5i, -1.3"), alt3)[0]
    assert match(_p("-1.1 +- 1.5i, -1.3, -15.4"), alt4)[0]


def test_published_numbers_are_the_papers(rows):
    pub = {(r.table, r.row): sorted((p["re"], p["im"]) for p in r.published) for r in rows}
    assert pub[(3, "Roll and Pitch")] == sorted([(-14.2, 0), (-24.6, 24.4), (-24.6, -24.4)])
    assert pub[(8, "LQR")] == sorted([(-4.3, 6.1), (-4.3, -6.1), (-5.4, 0), (-15.6, 0)])
    assert pub[(10, "LQG with integrator")] == sorted([(-0.7, 0.89), (-0.7, -0.89), (-0.77, 0)])


def test_match_rules():
    # within 2 % of the magnitude
    assert match(_p("-10.0"), [-10.15])[0]
    assert not match(_p("-10.0"), [-10.5])[0]
    # equal after rounding to the printed digits (-1.34 -> -1.3), though 3 % away
    assert match(_p("-1.3"), [-1.34])[0]
    # one-to-one: two published poles cannot share one computed pole
    assert not match(_p("-2.0, -2.01"), [-2.0, -9.0])[0]


def test_cli_paper_tables_json(capsys):
    from bench.cli import main

    assert main(["design", "--paper-tables", "--json"]) == 0
    out = capsys.readouterr()
    data = json.loads(out.out)
    assert len(data) == 9
    for obj in data:
        assert set(obj) == {"table", "row", "design_model", "weights", "published", "computed",
                            "reproduced", "note"}
        assert all(set(p) == {"re", "im"} for p in obj["published"] + obj["computed"])
    assert [o["reproduced"] for o in data] == [v for _, _, v in VERDICTS]
    assert "NOT reproduced" in out.err
