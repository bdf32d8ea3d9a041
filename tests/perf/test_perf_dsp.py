"""bench.plants.dsp against scipy.signal and scipy.stats, which a linear diagnosis no longer imports.

Each must give scipy's bits, and a whole diagnosis is the same with either.
"""

import shutil
import warnings

import numpy as np
import pytest
from scipy import signal, stats

from bench.diagnose import locate
from bench.diagnose.core import diagnose
from bench.plants import dsp, lti
from bench.plants.cards import ModelCard
from benchmarks.truthsim import TruthSpec, simulate_signals

ROLL = ([2687.0], [1.0, 15.36, 0.0, 0.0])  # paper eq. 28


def _models():
    """The replay models of a roll axis: nominal, lagged, damped, a pole moved, state-space."""
    m = lti.from_tf(*ROLL)
    return [m, lti.with_actuator_lag(m, 40.0), lti.with_sensor_lag(m, 25.0),
            lti.with_damping(m, 3.0), lti.with_pole_factor(m, 0.6), lti.rate_output(m),
            lti.with_sensor_lag(lti.with_actuator_lag(m, 12.0), 80.0)]


def _filters(rng):
    """(b, a) pairs: the discretised models with and without fractional delays, and random
    ones with a[0] != 1 (negative too), b shorter and longer than a, a FIR a = [a0]."""
    out = []
    for m in _models():
        for delay in (0.0, 0.0123, 0.06):
            d = lti.discrete_tf(m, 0.005, delay)
            out += [(b, d.a) for b in d.b0] + ([(b, d.a) for b in d.b1] if d.b1 is not None else [])
    for nb, na in ((1, 2), (3, 2), (2, 5), (6, 6), (7, 3), (4, 1), (1, 1)):
        b = rng.normal(size=nb)
        a = np.concatenate([[rng.choice([1.0, -2.5, 0.3])], 0.2 * rng.normal(size=na - 1)])
        out.append((b, a))
    return out


def test_a_c_compiler_gives_the_compiled_filter():
    if shutil.which("gcc") is None:
        pytest.skip("no C compiler: scipy.signal's lfilter is used")
    assert dsp._kernel() is not None


def test_lfilter_gives_scipys_bits():
    rng = np.random.default_rng(18)
    filters = _filters(rng)
    assert len(filters) > 30
    for n in (1, 2, 7, 400, 8000):
        x = np.cumsum(rng.normal(size=n)) * 0.01
        for b, a in filters:
            ref = signal.lfilter(b, a, x)
            got = dsp.lfilter(b, a, x)
            assert got.dtype == ref.dtype and got.shape == ref.shape
            assert np.array_equal(got, ref, equal_nan=True), (b, a, n)
            assert np.array_equal(dsp.lfilter(b, a, x, compiled=False), ref, equal_nan=True)
    # a strided view of the input, as a row of a 2-D array is not
    x = rng.normal(size=(2, 600))[:, ::3][0]
    b, a = filters[3]
    assert np.array_equal(dsp.lfilter(b, a, x), signal.lfilter(b, a, x))


def test_without_a_usable_cache_folder_lfilter_is_scipys(tmp_path, monkeypatch):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    monkeypatch.setenv("BENCH_CACHE_DIR", str(blocker / "cache"))
    monkeypatch.setattr(dsp, "_KERNEL", False)
    monkeypatch.setattr("bench.blocks.fmu_build._library_cache", {})
    b, a = [0.1, 0.2], [1.0, -0.9]
    x = np.arange(50.0)
    assert np.array_equal(dsp.lfilter(b, a, x), signal.lfilter(b, a, x))
    assert dsp._KERNEL is None


def test_lfilter_rejects_a_zero_leading_denominator():
    with pytest.raises(ValueError):
        dsp.lfilter([1.0], [0.0, 1.0], np.ones(3))


def _tf_cases():
    rng = np.random.default_rng(7)
    cases = [ROLL, ([1.0], [1.0, 0.0]), ([3.0, 1.0], [2.0, 3.0, 1.0]), ([5.0], [2.0]),
             ([1e-15, 2.0, 1.0], [1.0, 3.0, 2.0]),  # a negligible leading term: trimmed
             ([0.0, 0.0, 4.0], [0.0, 1.0, 2.0, 0.0]),  # leading zeros on both
             ([2.0, 1.0, 0.5], [1.0, 0.4, 0.1])]  # biproper: D != 0
    for order in range(1, 7):
        num = rng.normal(size=rng.integers(1, order + 2))
        cases.append((num, np.r_[rng.uniform(0.5, 3), rng.normal(size=order)]))
    return cases


@pytest.mark.parametrize("num, den", _tf_cases())
def test_tf2ss_gives_scipys_bits(num, den):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", signal.BadCoefficients)
        ref = signal.tf2ss(num, den)
    got = dsp.tf2ss(num, den)
    for g, r in zip(got, ref, strict=True):
        assert g.shape == r.shape and np.array_equal(g, r)


def test_tf2ss_rejects_an_improper_transfer_function():
    with pytest.raises(ValueError):
        dsp.tf2ss([1.0, 2.0, 3.0], [1.0, 1.0])


def test_ss2tf_gives_scipys_bits():
    models = _models() + [lti.from_tf(n, d) for n, d in _tf_cases()]
    for m in models:
        for i in range(m.n_outputs):
            args = (m.A, m.B, m.C[i:i + 1], m.D[i:i + 1])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", signal.BadCoefficients)
                ref = signal.ss2tf(*args)
            got = dsp.ss2tf(*args)
            assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    static = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[2.0]]))
    assert np.array_equal(dsp.ss2tf(*static)[0], signal.ss2tf(*static)[0])
    assert dsp.ss2tf(*static)[1] == signal.ss2tf(*static)[1]


@pytest.mark.parametrize("n, nperseg", [(64, 32), (200, 32), (1001, 64), (4000, 256), (777, 128)])
def test_welch_csd_and_coherence_give_scipys_bits(n, nperseg):
    rng = np.random.default_rng(n)
    u = rng.normal(size=n)
    y = signal.lfilter([0.2, 0.1], [1.0, -0.7], u) + 0.3 * rng.normal(size=n) + 1.5
    fs = 200.0
    for ours, theirs, args in ((dsp.welch, signal.welch, (u,)), (dsp.csd, signal.csd, (u, y)),
                               (dsp.coherence, signal.coherence, (u, y))):
        f, P = ours(*args, fs=fs, nperseg=nperseg)
        f_ref, P_ref = theirs(*args, fs=fs, nperseg=nperseg)
        assert np.array_equal(f, f_ref)
        assert P.dtype == P_ref.dtype and P.shape == P_ref.shape
        assert np.array_equal(P, P_ref)


def test_chi2_ppf_is_scipys():
    for df in range(1, 400):
        for q in (0.5, 0.95, 0.999):
            assert dsp.chi2_ppf(q, df) == stats.chi2.ppf(q, df)


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")  # scipy's tf2ss, patched in
def test_a_diagnosis_is_the_same_with_scipy_signals_functions(monkeypatch):
    """A 20 s record whose delay makes the residual coherent with the input (the bands run):
    the whole diagnosis, with scipy.signal's and scipy.stats's functions patched back in, is
    the same JSON to the last digit (timings aside)."""
    card = ModelCard(kind="transfer_function", name="roll_axis", input="u", output="roll",
                     num=ROLL[0], den=ROLL[1])
    sig = simulate_signals(TruthSpec("t_delay", "test", 4301, {"input_delay": 0.06}, duration_s=20.0))

    def clean(doc):
        for key in ("cpu_s", "runtime_s"):
            doc.pop(key, None)
        return doc

    ours = clean(diagnose(card, sig).to_json())
    assert ours["bands"] and ours["windows"]  # the frequency and time locators found something
    monkeypatch.setattr(lti, "lfilter", signal.lfilter)
    monkeypatch.setattr(lti, "tf2ss", signal.tf2ss)
    monkeypatch.setattr(lti, "ss2tf", signal.ss2tf)
    monkeypatch.setattr(locate, "welch", signal.welch)
    monkeypatch.setattr(locate, "csd", signal.csd)
    monkeypatch.setattr(locate, "coherence", signal.coherence)
    monkeypatch.setattr(locate, "chi2_ppf", stats.chi2.ppf)
    theirs = clean(diagnose(card, sig).to_json())
    assert ours == theirs
