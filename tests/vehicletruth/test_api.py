"""The truth's API as the contract states it: determinism, records on disk, the set, its twins."""

import json

import numpy as np
import pytest

from benchmarks.vehicletruth import (
    CONCEALED,
    Expect,
    FlightSpec,
    dev_twins,
    read_record,
    simulate,
    write_record,
)
from benchmarks.vehicletruth.spec import CATALOGUE, OUT_OF_CATALOGUE, effect_items

VEHICLE_LEVEL = ("motor_efficiency", "cg_offset", "imu_rotation", "gyro_bias", "accel_bias",
                 "thrust_drift", "rotational_drag", "motor_lag", "input_delay", "quantization",
                 "sensor_lag")


def test_deterministic_for_a_seed_and_different_across_seeds():
    spec = FlightSpec(name="a", category="test", seed=21, duration_s=8)
    a, b = simulate(spec), simulate(spec)
    assert a.columns.keys() == b.columns.keys()
    for k in a.columns:
        np.testing.assert_array_equal(a.columns[k], b.columns[k])
    c = simulate(FlightSpec(name="a", category="test", seed=22, duration_s=8))
    assert not np.array_equal(a.columns["p"], c.columns["p"])


def test_record_written_and_read_back_bit_identical(tmp_path):
    rec = simulate(FlightSpec(name="rt", category="test", seed=3, duration_s=3, log_rate_hz=250,
                              commands="motor"))
    path = write_record(rec, tmp_path / "out")
    assert path == tmp_path / "out" / "rt.csv"
    assert path.read_text().splitlines()[0].split(",")[0] == "time"
    back = read_record(path)
    assert list(back.columns) == list(rec.columns)
    for k in rec.columns:
        np.testing.assert_array_equal(back.columns[k], rec.columns[k])
    meta = json.loads((tmp_path / "out" / "rt.json").read_text())
    assert meta == back.meta and meta["log_rate_hz"] == 250 and meta["kind"] == "flight"


def test_bad_specs_are_refused_with_the_field():
    with pytest.raises(ValueError, match="motor must be 1..4"):
        FlightSpec(name="x", category="t", seed=1,
                   effects={"motor_efficiency": {"motor": 5, "efficiency": 0.9}})
    with pytest.raises(ValueError, match="expected keys"):
        FlightSpec(name="x", category="t", seed=1, effects={"cg_offset": {"x_m": 0.01}})
    with pytest.raises(ValueError, match="not in the catalogue"):
        FlightSpec(name="x", category="t", seed=1, effects={"magic": {}})
    with pytest.raises(ValueError, match="log_rate_hz"):
        FlightSpec(name="x", category="t", seed=1, log_rate_hz=300)


def test_the_concealed_set_has_every_required_category():
    cats = {}
    for spec, exp in CONCEALED:
        cats.setdefault(spec.category, []).append((spec, exp))
        assert isinstance(exp, Expect)
    clean = [s for s, e in cats["clean"] if s.kind == "flight"]
    assert len(clean) >= 20 and all(e.kind == "clean" and not s.effects for s, e in cats["clean"])
    on_flights = {n for s, e in cats["vehicle"] if s.kind == "flight" for n, _ in effect_items(s.effects)}
    assert set(VEHICLE_LEVEL) <= on_flights
    assert all(len(s.effects) >= 2 for s, _ in cats["two_effects"])
    ooc = {n for s, _ in cats["ooc"] for n in s.effects}
    assert len(ooc) >= 4 and ooc <= set(OUT_OF_CATALOGUE)
    for s, e in cats["ooc"]:
        assert e.kind == "ooc"
        assert all(set(a) <= set(CATALOGUE) for a in e.alternatives)
    assert {s.kind for s, _ in cats["stand"]} == {"stand_roll", "stand_pitch", "stand_yaw", "stand_altitude"}
    assert all(e.kind == "tie" and e.alternatives for _, e in cats["tie"])
    names = [s.name for s, _ in CONCEALED]
    seeds = [s.seed for s, _ in CONCEALED]
    assert len(set(names)) == len(names) and len(set(seeds)) == len(seeds)
    # names and sidecars never hint at the answer
    assert all(s.name.startswith("vt") and s.name[2:].isdigit() for s, _ in CONCEALED)


def test_dev_twins_shift_the_seeds_only():
    twins = dev_twins(2)
    assert len(twins) == len(CONCEALED)
    for (s, e), (t, f) in zip(CONCEALED, twins):
        assert t.seed == s.seed + 200000 and t.name == "dev2_" + s.name
        assert t.effects == s.effects and f is e and t.maneuver == s.maneuver
    with pytest.raises(ValueError):
        dev_twins(0)


def test_a_twin_is_a_different_flight_of_the_same_spec():
    spec = dev_twins(1)[0][0]
    short = [FlightSpec(**{**spec.__dict__, "duration_s": 6.0, "seed": s})
             for s in (spec.seed, spec.seed + 1)]
    a, b = (simulate(x) for x in short)
    assert not np.array_equal(a.columns["ref_phi"], b.columns["ref_phi"]) or \
        not np.array_equal(a.columns["p"], b.columns["p"])


def test_command_line_writes_twins_and_their_answers(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "t"
    proc = subprocess.run([sys.executable, "-m", "benchmarks.vehicletruth", "--dev", "3", "--only", "tie",
                           "--out", str(out)], cwd=root, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    exp = json.loads((out / "expect.json").read_text())
    assert sorted(exp) == [f"dev3_{s.name}" for s, _ in CONCEALED if s.category == "tie"]
    for name, e in exp.items():
        assert e["kind"] == "tie" and (out / f"{name}.csv").exists() and (out / f"{name}.json").exists()
    bad = subprocess.run([sys.executable, "-m", "benchmarks.vehicletruth", "--dev", "1", "--only", "nope",
                          "--out", str(out)], cwd=root, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "no category 'nope'" in bad.stderr and "Traceback" not in bad.stderr
