"""bench.diagnose.solvers against scipy.optimize, which the diagnosis no longer imports.

Each solver must evaluate the very points scipy's evaluates, in the same order, and return
scipy's bits; a whole diagnosis that finds effects (fits, joint polish, profile intervals) is
the same with scipy's functions patched back in.
"""

import json
import math

import numpy as np
import pytest
from scipy import optimize

from bench.diagnose import fit, solvers, uncertainty
from bench.diagnose.core import diagnose
from bench.plants.cards import ModelCard
from benchmarks.truthsim import TruthSpec, simulate_signals


def _recording(f):
    """f, and the list of the arguments it was called with (copies)."""
    seen = []

    def g(x):
        seen.append(np.array(x, dtype=float, copy=True))
        return f(x)
    return g, seen


def _same_points(a, b) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


SCALAR = {  # name -> (f, lo, hi): smooth, flat, kinked, jagged, multi-modal, at a bound
    "quadratic": (lambda x: (x - 0.3) ** 2, -1.0, 2.0),
    "quartic": (lambda x: (x - 1.7) ** 4 + 0.1 * x, -3.0, 3.0),
    "kink": (lambda x: abs(x - 0.123456), -1.0, 1.0),
    "flat": (lambda x: 1.0, 0.0, 1.0),
    "cosine": (lambda x: math.cos(3.0 * x) + 0.1 * x * x, -4.0, 4.0),
    "staircase": (lambda x: math.floor(7.0 * x) / 7.0 + (x - 0.4) ** 2, 0.0, 1.0),
    "at_bound": (lambda x: math.exp(x), -2.0, 5.0),
    "log_coord": (lambda z: (math.exp(z) - 12.0) ** 2 / 100.0, math.log(0.3), math.log(300.0)),
    "numpy_scalar": (lambda x: np.float64(np.sin(x) * (x - 0.2)), np.float64(-1.3), np.float64(0.9)),
    "degenerate": (lambda x: (x - 1.0) ** 2, 0.5, 0.5),
}


@pytest.mark.parametrize("name", sorted(SCALAR))
@pytest.mark.parametrize("xatol", [1e-5, 1e-4 * 7.0, 0.3])
def test_bounded_minimisation_gives_scipys_bits(name, xatol):
    f, lo, hi = SCALAR[name]
    g1, ours_seen = _recording(f)
    g2, theirs_seen = _recording(f)
    ours = solvers.minimize_bounded(g1, lo, hi, xatol=xatol)
    theirs = optimize.minimize_scalar(g2, bounds=(lo, hi), method="bounded", options={"xatol": xatol})
    assert _same_points(ours_seen, theirs_seen)
    assert ours.x == theirs.x and ours.fun == theirs.fun and ours.nfev == theirs.nfev


def test_bounded_minimisation_stops_at_its_budget_and_refuses_bad_bounds():
    f = lambda x: math.cos(40.0 * x) + x  # noqa: E731
    ours = solvers.minimize_bounded(f, 0.0, 1.0, xatol=1e-12, maxfev=7)
    theirs = optimize.minimize_scalar(f, bounds=(0.0, 1.0), method="bounded",
                                      options={"xatol": 1e-12, "maxiter": 7})
    assert (ours.x, ours.fun, ours.nfev) == (theirs.x, theirs.fun, theirs.nfev) and ours.nfev == 7
    for lo, hi in ((1.0, 0.0), (0.0, math.inf), (math.nan, 1.0)):
        with pytest.raises(ValueError):
            solvers.minimize_bounded(f, lo, hi)


def _rosenbrock(z):
    return float(sum(100.0 * (z[1:] - z[:-1] ** 2) ** 2 + (1.0 - z[:-1]) ** 2))


VECTOR = {  # name -> (f, simplex)
    "rosenbrock_2": (_rosenbrock, np.array([[-1.2, 1.0], [-0.9, 1.0], [-1.2, 1.3]])),
    "rosenbrock_3": (_rosenbrock, np.vstack([np.zeros(3)] + [np.eye(3)[i] * 0.4 for i in range(3)])),
    "delay_lag": (lambda z: (math.exp(z[0]) - 0.06) ** 2 * 1e4 + (z[1] - math.log(15.0)) ** 2
                  + 0.3 * (math.exp(z[0]) - 0.06) * (z[1] - math.log(15.0)),
                  np.array([[math.log(0.1), 2.0], [math.log(0.1) + 0.5, 2.0], [math.log(0.1), 2.6]])),
    "plateau": (lambda z: max(abs(z[0]), abs(z[1]), 0.01), np.array([[1.0, 1.0], [2.0, 1.0], [1.0, 2.0]])),
    "clipped": (lambda z: float(np.sum((np.clip(z, -1.0, 0.5) - 0.25) ** 2)),
                np.array([[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]])),
    "one_dim": (lambda z: (z[0] - 3.0) ** 2 + 1.0, np.array([[0.0], [0.7]])),
    "array_valued": (lambda z: np.array([[(z[0] - 1.0) ** 2 + (z[1] + 2.0) ** 2]]),
                     np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])),
}


@pytest.mark.parametrize("name", sorted(VECTOR))
@pytest.mark.parametrize("options", [{"xatol": 1e-4, "fatol": 1e-6, "maxfev": 120},
                                     {"xatol": 1e-8, "fatol": 1e-12, "maxfev": 37},
                                     {"xatol": 1e-3, "fatol": 1e-3}])
def test_nelder_mead_gives_scipys_bits(name, options):
    f, simplex = VECTOR[name]
    g1, ours_seen = _recording(f)
    g2, theirs_seen = _recording(f)
    ours = solvers.nelder_mead(g1, simplex, **options)
    theirs = optimize.minimize(g2, simplex[0], method="Nelder-Mead",
                               options={"initial_simplex": simplex, **options})
    assert _same_points(ours_seen, theirs_seen)
    assert np.array_equal(ours.x, theirs.x) and ours.fun == theirs.fun and ours.nfev == theirs.nfev
    assert ours.nfev <= options.get("maxfev", 200 * simplex.shape[1])


def test_nelder_mead_does_not_change_the_given_simplex():
    simplex = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    before = simplex.copy()
    solvers.nelder_mead(lambda z: float(np.sum((z - 0.3) ** 2)), simplex)
    assert np.array_equal(simplex, before)
    with pytest.raises(ValueError):
        solvers.nelder_mead(lambda z: 0.0, np.zeros((2, 2)))


ROOTS = {  # name -> (f, a, b)
    "cubic": (lambda x: x ** 3 - 2.0 * x - 5.0, 2.0, 3.0),
    "reversed": (lambda x: 1.0 - x * x, 0.0, 4.0),
    "exp": (lambda x: math.exp(x) - 10.0, -5.0, 10.0),
    "steep": (lambda x: math.tanh(50.0 * (x - 0.3217)), -1.0, 1.0),
    "step": (lambda x: -1.0 if x < 0.61 else 2.0, 0.0, 1.0),
    "flat_then_steep": (lambda x: x ** 9 - 1e-3, 0.0, 2.0),
    "root_at_a": (lambda x: x - 1.0, 1.0, 3.0),
    "root_at_b": (lambda x: x - 3.0, 1.0, 3.0),
    "numpy_value": (lambda x: np.float64(np.cos(x) - x), 0.0, 1.0),
}


@pytest.mark.parametrize("name", sorted(ROOTS))
@pytest.mark.parametrize("xtol", [2e-12, 1e-6, 1e-2])
def test_brentq_gives_scipys_bits(name, xtol):
    f, a, b = ROOTS[name]
    g1, ours_seen = _recording(f)
    g2, theirs_seen = _recording(f)
    ours = solvers.brentq(g1, a, b, xtol=xtol)
    theirs = optimize.brentq(g2, a, b, xtol=xtol)
    assert _same_points(ours_seen, theirs_seen)
    assert ours == theirs


def test_brentq_refuses_what_scipy_refuses():
    with pytest.raises(ValueError, match="different signs"):
        solvers.brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        solvers.brentq(lambda x: math.nan, -1.0, 1.0)
    with pytest.raises(ValueError, match="xtol"):
        solvers.brentq(lambda x: x, -1.0, 1.0, xtol=0.0)
    step = ROOTS["step"][0]
    with pytest.raises(RuntimeError, match="converge"):
        solvers.brentq(step, 0.0, 1.0, maxiter=3)
    with pytest.raises(RuntimeError, match="converge"):
        optimize.brentq(step, 0.0, 1.0, maxiter=3)


def test_a_diagnosis_that_finds_effects_is_the_same_with_scipy_optimize(monkeypatch):
    """A 20 s record with a delay and a lag: single fits (grid + bounded Brent), the joint
    Nelder-Mead polish and the profile intervals (Brent's roots) all run; the JSON is the same
    with scipy.optimize's functions in their place."""
    card = ModelCard(kind="transfer_function", name="roll_axis", input="u", output="roll",
                     num=[2687.0], den=[1.0, 15.36, 0.0, 0.0])
    sig = simulate_signals(TruthSpec("t_delay_lag", "test", 9401,
                                     {"input_delay": 0.06, "actuator_lag": 15.0}, duration_s=20.0))
    calls = {"bounded": 0, "nm": 0, "brentq": 0}

    def count(name, fn):
        def wrapped(*a, **k):
            calls[name] += 1
            return fn(*a, **k)
        return wrapped

    monkeypatch.setattr(solvers, "minimize_bounded", count("bounded", solvers.minimize_bounded))
    monkeypatch.setattr(solvers, "nelder_mead", count("nm", solvers.nelder_mead))
    monkeypatch.setattr(solvers, "brentq", count("brentq", solvers.brentq))

    def outcome(d):
        """The JSON (timings aside) and the unrounded numbers behind it."""
        doc = d.to_json()
        for key in ("cpu_s", "runtime_s"):
            doc.pop(key, None)
        raw = [(c.names, c.params, c.sse, c.bic, c.score) for c in d.explanation.candidates]
        return json.dumps(doc, sort_keys=True), raw, d.intervals

    ours = outcome(diagnose(card, sig))
    assert all(calls.values()), calls  # every solver took part
    assert ours[2], "the record must make the diagnosis find effects (and their intervals)"

    def scipy_bounded(fun, lo, hi, *, xatol):
        return optimize.minimize_scalar(fun, bounds=(lo, hi), method="bounded",
                                        options={"xatol": xatol})

    def scipy_nm(fun, simplex, **options):
        return optimize.minimize(fun, simplex[0], method="Nelder-Mead",
                                 options={"initial_simplex": simplex, **options})

    monkeypatch.setattr(solvers, "minimize_bounded", scipy_bounded)
    monkeypatch.setattr(solvers, "nelder_mead", scipy_nm)
    monkeypatch.setattr(solvers, "brentq", lambda f, a, b, **k: optimize.brentq(f, a, b, **k))
    assert fit.solvers is solvers and uncertainty.solvers is solvers
    assert outcome(diagnose(card, sig)) == ours
