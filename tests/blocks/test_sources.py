"""Sources on the tick grid: step/ramp/sine exact, Table 2 chirps vs scipy, PRBS, CSV table."""

import math

import numpy as np
import pytest
import scipy.signal

from bench.blocks.sources import (
    PRBS,
    Chirp,
    Constant,
    Ramp,
    Sine,
    SquareChirp,
    Step,
    Table,
    chirp,
    square_chirp,
)
from bench.cosim.master import Master
from bench.cosim.system import System
from bench.errors import ConfigError, DataError


def run(*blocks, stop=1.0, step=1e-3):
    s = System(step_s=step)
    for b in blocks:
        s.add(b)
    return Master(s).run(stop)


def test_constant_and_unit():
    r = run(Constant("c", value=2.5, unit="rad"), stop=0.01)
    assert np.all(r["c.y"] == 2.5)
    assert r.units == ["rad"]


def test_step_switches_at_the_tick_even_when_k_times_h_rounds_below():
    h, k = 0.3, 3
    assert k * h < 0.9  # 3 * 0.3 = 0.8999999999999999: the tick is 0.9 s, its float a hair below
    r = run(Step("s", time_s=0.9, initial=-1.0, final=3.0), stop=(k + 5) * h, step=h)
    y = r["s.y"]
    assert np.all(y[:k] == -1.0) and np.all(y[k:] == 3.0)


def test_ramp_and_sine_match_their_formulas():
    r = run(Ramp("r", slope_per_s=2.0, start_s=0.25, initial=1.0),
            Sine("s", frequency_hz=3.0, amplitude=0.5, phase_rad=0.2, mean=1.0), stop=1.0)
    t = r.time
    np.testing.assert_allclose(r["r.y"], 1.0 + 2.0 * np.maximum(0.0, t - 0.25), rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["s.y"], 1.0 + 0.5 * np.sin(2 * np.pi * 3.0 * t + 0.2), atol=1e-12)


def test_chirp_is_scipy_linear_sweep_with_table2_parameters():
    # Table 2 excitation: mean 0.5 M_cmd, amplitude 0.1, 0-10 Hz over 60 s
    b = Chirp("c", mean=0.5, amplitude=0.1, f0_hz=0.0, f1_hz=10.0, duration_s=60.0)
    r = run(b, stop=60.0, step=1e-3)
    ref = 0.5 + 0.1 * scipy.signal.chirp(r.time, 0.0, 60.0, 10.0, method="linear", phi=-90)
    np.testing.assert_allclose(r["c.y"], ref, atol=1e-9)
    np.testing.assert_allclose(chirp(r.time, mean=0.5, amplitude=0.1, duration_s=60.0), ref, atol=1e-9)
    # instantaneous frequency near the end ~ 10 Hz: ~20 mean crossings in the last second
    last = r["c.y"][r.time >= 59.0] - 0.5
    crossings = np.count_nonzero(np.diff(np.sign(last)) != 0)
    assert 18 <= crossings <= 21


def test_chirp_is_mean_outside_its_window():
    b = Chirp("c", mean=0.49, amplitude=0.0725, f0_hz=1.0, f1_hz=5.0, duration_s=1.0, start_s=0.5)
    assert b.value(0.2) == 0.49 and b.value(1.7) == 0.49
    assert b.value(0.5) == pytest.approx(0.49)        # sine phase: starts at the mean, no jump
    assert b.value(0.55) != pytest.approx(0.49)


def test_square_chirp_is_the_sign_of_the_chirp():
    kw = dict(mean=0.49, amplitude=0.0725, f0_hz=0.0, f1_hz=10.0, duration_s=60.0)  # Table 2
    b = SquareChirp("q", **kw)
    r = run(b, stop=10.0)
    y = r["q.y"]
    assert set(np.round(y, 12)) == {round(0.49 - 0.0725, 12), round(0.49 + 0.0725, 12)}
    s = np.sin(2 * np.pi * (10.0 / 120.0) * r.time ** 2)
    np.testing.assert_array_equal(y > 0.49, s >= 0)
    np.testing.assert_allclose(square_chirp(r.time, **kw), y, atol=1e-12)


def test_prbs_is_seeded_binary_and_maximum_length():
    a = PRBS("p", amplitude=0.2, mean=0.1, bit_s=0.01, order=5, seed=7)
    b = PRBS("p", amplitude=0.2, mean=0.1, bit_s=0.01, order=5, seed=7)
    c = PRBS("p", amplitude=0.2, mean=0.1, bit_s=0.01, order=5, seed=8)
    np.testing.assert_array_equal(a.bits, b.bits)
    assert len(a.bits) == 31 and a.bits.sum() == 16       # an m-sequence has 2**(n-1) ones
    r = run(a, stop=0.62)
    y = r["p.y"]
    assert set(np.round(y, 12)) == {round(-0.1, 12), round(0.3, 12)}
    # each bit lasts 10 ticks; the sequence repeats after 31 bits = 0.31 s
    assert np.all(y[:310].reshape(31, 10) == y[:310].reshape(31, 10)[:, :1])
    np.testing.assert_array_equal(y[:310], y[310:620])
    assert not np.array_equal(a.bits, c.bits)  # another seed starts the LFSR elsewhere


def test_table_linear_and_zoh_with_t_alias(tmp_path):
    f = tmp_path / "sig.csv"
    f.write_text("t,u\n0.0,0.0\n0.1,1.0\n0.3,-1.0\n")
    lin = Table("a", path=str(f))
    zoh = Table("b", path=str(f), interpolation="zoh")
    r = run(lin, zoh, stop=0.5)
    t = r.time
    np.testing.assert_allclose(r["a.y"], np.interp(t, [0.0, 0.1, 0.3], [0.0, 1.0, -1.0]), atol=1e-12)
    expect_zoh = np.where(t < 0.1 - 1e-9, 0.0, np.where(t < 0.3 - 1e-9, 1.0, -1.0))
    np.testing.assert_array_equal(r["b.y"], expect_zoh)


def test_table_errors_name_the_file_and_column(tmp_path):
    f = tmp_path / "two.csv"
    f.write_text("time,a,b\n0,1,2\n1,3,4\n")
    with pytest.raises(DataError, match="name the column"):
        Table("x", path=str(f))
    with pytest.raises(DataError, match="did you mean 'a'"):
        Table("x", path=str(f), column="aa")
    assert Table("x", path=str(f), column="b").value(0.5) == pytest.approx(3.0)
    with pytest.raises(DataError, match="file not found"):
        Table("x", path=str(tmp_path / "none.csv"))


@pytest.mark.parametrize("cls,kw,match", [
    (Chirp, {"duration_s": 0.0}, "duration_s"),
    (Sine, {"frequency_hz": "fast"}, "frequency_hz"),
    (PRBS, {"order": 1}, "order"),
    (Step, {"final": math.nan}, "final"),
    (Table, {"path": "x.csv", "interpolation": "cubic"}, "interpolation"),
])
def test_bad_parameters_are_one_clear_error(cls, kw, match):
    with pytest.raises(ConfigError, match=match):
        cls("b", **kw)
