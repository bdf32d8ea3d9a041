"""The BNO055-like sensors: Euler steps and update rate, noise, and what the log carries."""

import math

import numpy as np
import pytest

from benchmarks.vehicletruth import FlightSpec, Maneuver, Nominal, Sensors, simulate
from benchmarks.vehicletruth.flight import mix


def _rec(**kw):
    kw.setdefault("duration_s", 10)
    kw.setdefault("maneuver", Maneuver(style="chirps"))
    return simulate(FlightSpec(name="s", category="test", seed=7, **kw))


@pytest.mark.parametrize("mode,step", [("deg", math.radians(1 / 16)), ("rad", 1 / 900)])
def test_euler_output_is_quantised_in_the_selected_unit(mode, step):
    rec = _rec(sensors=Sensors(mode=mode), log_rate_hz=200)
    for name in ("phi", "theta", "psi"):
        k = rec.columns[name] / step
        assert np.abs(k - np.round(k)).max() < 1e-6
        assert len(np.unique(np.round(k))) > 20          # it moves
    g = rec.columns["p"] / step                          # the gyro: 1/16 dps or 1/900 rad/s
    assert np.abs(g - np.round(g)).max() < 1e-6


def test_fused_euler_updates_at_100_hz_and_is_held():
    rec = _rec(log_rate_hz=500)                          # 5 log samples per fusion output
    t = rec.columns["time"]
    phi = rec.columns["phi"]
    change = np.flatnonzero(np.diff(phi) != 0) + 1
    gaps = np.diff(t[change])
    # changes only ever happen on the 100 Hz grid of one phase
    assert np.allclose(np.round(gaps / 0.01), gaps / 0.01, atol=1e-6)
    phase = np.round((t[change] % 0.01) / 0.002)
    assert len(np.unique(phase)) == 1
    # the gyro is read at every tick (500 Hz), not held
    assert np.mean(np.diff(rec.columns["p"]) != 0) > 0.5


def test_gyro_noise_level_is_the_stated_one():
    rec = _rec(maneuver=Maneuver(axes=()), duration_s=10, log_rate_hz=200,
               sensors=Sensors(gyro_noise=0.01))
    assert np.std(rec.columns["q"]) == pytest.approx(0.01, rel=0.08)


def test_motor_command_columns_are_eq_10_of_the_axis_commands():
    a = _rec(commands="axis")
    m = _rec(commands="motor")
    assert "m1_cmd" in m.columns and "tau_x_cmd" not in m.columns
    ms = mix(a.columns["f_t_cmd"], a.columns["tau_x_cmd"], a.columns["tau_y_cmd"], a.columns["tau_z_cmd"])
    for i in range(4):
        np.testing.assert_allclose(m.columns[f"m{i + 1}_cmd"], ms[i], atol=1e-15)
    np.testing.assert_array_equal(a.columns["phi"], m.columns["phi"])   # the same flight


def test_sidecar_states_the_card_not_the_truth():
    spec = FlightSpec(name="x", category="vehicle", seed=3, duration_s=5,
                      effects={"motor_efficiency": {"motor": 2, "efficiency": 0.8}},
                      nominal=Nominal(unknown_steps=("phi", "theta", "psi")))
    meta = simulate(spec).meta
    text = repr(meta)
    assert "efficiency" not in text and "vehicle'" not in repr(meta.get("category"))
    assert meta["nominal"]["delay_s"] == {"roll": 0.06, "pitch": 0.06, "yaw": 0.06, "collective": 0.0}
    q = meta["nominal"]["sensors"]["quantization"]
    assert "phi" not in q and q["p"] == pytest.approx(math.radians(1 / 16))
    assert meta["nominal"]["sensors"]["euler"]["rate_hz"] == 100


def test_stand_record_logs_its_axis_only():
    rec = _rec(kind="stand_roll", maneuver=Maneuver(style="steps"))
    assert set(rec.columns) == {"time", "f_t_cmd", "tau_x_cmd", "phi", "p", "ref_phi"}
    assert np.ptp(rec.columns["phi"]) > 0.05
