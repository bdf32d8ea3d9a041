"""Issue 15 acceptance on the independent vehicle truth (benchmarks.vehicletruth), with seeds that
are not the concealed set's: a clean multi-axis flight, each vehicle-level effect on a full
flight, an out-of-catalogue record, the corrected vehicle re-flown by --recheck."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml

from bench.cli import main
from bench.diagnose.core import diagnose
from benchmarks.diagnose_vehicle import card_from_meta, signals_of
from benchmarks.vehicletruth import FlightSpec, simulate, write_record
from benchmarks.vehicletruth.flight import FUSION_WC_YAW
from benchmarks.vehicletruth.spec import Maneuver, Nominal

ROOT = Path(__file__).resolve().parents[2]
SEED = 7_310_000  # far from the concealed set's seeds and its development twins'


def _diagnose(effects=None, *, seed=0, duration_s=30.0, style="mixed", maneuver_kw=None, **kw):
    spec = FlightSpec(name="t", category="test", seed=SEED + seed, duration_s=duration_s,
                      maneuver=Maneuver(style=style, **(maneuver_kw or {})), effects=effects or {},
                      **kw)
    rec = simulate(spec)
    return diagnose(card_from_meta(rec.meta, rec.columns), signals_of(rec)).to_json()


def _found(doc) -> dict:
    return {e["evidence"]["label"]: e["parameters"] for e in doc["effects"]}


@pytest.mark.slow
def test_clean_multi_axis_truth_flight_has_no_missing_physics():
    doc = _diagnose(seed=1, style="steps")
    assert doc["verdict"] == "no_missing_physics", (doc["effects"], doc["residual_structure"])


VEHICLE_EFFECTS = [
    ("motor_efficiency", {"motor": 2, "efficiency": 0.88}, "motor_efficiency[motor=2]", "efficiency"),
    ("cg_offset", {"x_m": 0.0, "y_m": 0.01}, "cg_offset", "y_m"),
    ("imu_rotation", {"roll_rad": 0.0, "pitch_rad": 0.0, "yaw_rad": math.radians(3)},
     "imu_rotation", "yaw_rad"),
    ("gyro_bias", {"p": 0.012, "q": 0.0, "r": 0.0}, "gyro_bias", "p"),
    ("accel_bias", {"x": 0.0, "y": 0.0, "z": 0.3}, "accel_bias", "z"),
    ("thrust_drift", {"rate_per_s": -0.003}, "thrust_drift", "rate_per_s"),
    ("rotational_drag", {"axis": "yaw", "linear": 0.0, "quadratic": 0.05},
     "rotational_drag[axis=yaw]", "quadratic"),
    ("motor_lag", {"motor": 3, "cutoff_rad_s": 9.0}, "motor_lag[motor=3]", "cutoff_rad_s"),
    ("input_delay", {"axis": "pitch", "delay_s": 0.09}, "input_delay[axis=pitch]", "delay_s"),
    ("sensor_lag", {"output": "height", "cutoff_rad_s": 5.0}, "sensor_lag[output=height]",
     "cutoff_rad_s"),
]


@pytest.mark.slow
@pytest.mark.parametrize("name,params,label,key", VEHICLE_EFFECTS, ids=[v[0] for v in VEHICLE_EFFECTS])
def test_vehicle_effect_is_found_on_a_truth_flight(name, params, label, key):
    doc = _diagnose({name: params}, seed=10 + [v[0] for v in VEHICLE_EFFECTS].index(name))
    found = _found(doc)
    assert doc["verdict"] == "mismatch", (doc["verdict"], found, doc.get("unexplained"))
    assert list(found) == [label], found
    got, want = found[label][key], params[key]
    tol = 0.005 if name == "input_delay" else 0.1 * abs(want)
    assert abs(got - want) <= tol, (got, want)


@pytest.mark.slow
def test_unstated_euler_steps_are_found_as_output_quantisation():
    doc = _diagnose(seed=30, nominal=Nominal(unknown_steps=("phi", "theta", "psi")))
    found = _found(doc)
    assert set(found) == {f"quantization[output={o}]" for o in ("phi", "theta", "psi")}, found
    assert found["quantization[output=phi]"]["step"] == pytest.approx(math.radians(1 / 16), rel=1e-3)


@pytest.mark.slow
def test_out_of_catalogue_physics_is_unexplained():
    """Turbulence (random wrenches) is nothing the catalogue names: no story, and what is left is
    pointed at."""
    doc = _diagnose({"wind_gusts": {"force_n": 0.4, "torque_nm": 0.01, "bandwidth_rad_s": 3.0}},
                    seed=40)
    assert doc["verdict"] == "unexplained", (doc["verdict"], _found(doc))
    u = doc["unexplained"]
    assert u["output"] and u["signal"] and u["z"] > u["threshold"]


@pytest.mark.slow
def test_recheck_flies_the_cases_on_the_diagnosed_weak_motor(tmp_path, capsys):
    """`-o` writes the corrected vehicle, `--recheck` re-flies the roll LQG on it: the 20 %
    weak motor fails the spec the nominal vehicle passes."""
    spec = FlightSpec(name="weak", category="test", seed=SEED + 50, duration_s=30.0,
                      maneuver=Maneuver(style="mixed"),
                      effects={"motor_efficiency": {"motor": 1, "efficiency": 0.8}})
    rec = simulate(spec)
    data = write_record(rec, tmp_path)
    card = card_from_meta(rec.meta, rec.columns)
    card_path = tmp_path / "quad.yaml"
    card_path.write_text(yaml.safe_dump(card.to_yaml_dict(), sort_keys=False))
    cases = tmp_path / "cases"
    cases.mkdir()
    case = yaml.safe_load((ROOT / "testcases" / "roll_lqg.yaml").read_text())
    case.update(plant={"python": "quadrotor"}, record=False,
                controller=str(ROOT / "controllers" / "roll_lqg.yaml"))
    (cases / "roll_lqg.yaml").write_text(yaml.safe_dump(case))
    fixed = tmp_path / "fixed.yaml"
    code = main(["diagnose", "--model", str(card_path), "--data", str(data), "--json",
                 "-o", str(fixed), "--recheck", str(cases)])
    io = capsys.readouterr()
    assert code == 0, io.err
    doc = json.loads(io.out)
    assert "motor_efficiency[motor=1]" in _found(doc)
    row, = doc["recheck"]
    assert row["before"]["verdict"] == "pass" and row["after"]["verdict"] == "fail"
    assert "roll_lqg: pass -> fail" in io.err


@pytest.mark.slow
def test_collective_lag_on_an_altitude_rig_is_not_crowded_out_by_the_four_motors():
    """Flown on the collective alone, a lag on motor 1, 2, 3 or 4 screens identically; the four
    must count as one candidate, or they fill the refined singles and the collective's own lag
    is never tried (the diagnosis then named a delay plus a 3.4 rad/s lag on "motor 1")."""
    doc = _diagnose({"actuator_lag": {"axis": "collective", "cutoff_rad_s": 8.0}}, seed=40,
                    duration_s=40.0, style="steps", kind="stand_altitude", log_rate_hz=200)
    found = _found(doc)
    assert doc["verdict"] == "mismatch", (doc["verdict"], found)
    assert list(found) == ["actuator_lag[axis=collective]"], found
    assert found["actuator_lag[axis=collective]"]["cutoff_rad_s"] == pytest.approx(8.0, rel=0.1)


@pytest.mark.slow
def test_a_dominant_effect_is_reported_without_a_companion_fitting_its_approximation():
    """Yaw play on a full flight: our backlash acts on the log's samples, the truth's between
    them at 1 kHz, and the small structured difference is worth a BIC of ~50 to an input bias
    (or a deadzone) -- 0.3 % of the play's own support.  A member must explain at least
    SHARE_MIN of the strongest other member's support, so the play is reported alone."""
    doc = _diagnose({"backlash": {"axis": "yaw", "width": 0.02}}, seed=41)
    found = _found(doc)
    assert doc["verdict"] == "mismatch", (doc["verdict"], found)
    assert list(found) == ["backlash[axis=yaw]"], found
    assert found["backlash[axis=yaw]"]["width"] == pytest.approx(0.02, rel=0.1)
    subordinate = [c for c in doc["candidates"] if c["status"] == "subordinate"]
    assert any(set(c["effects"]) > {"backlash[axis=yaw]"} for c in subordinate), doc["candidates"]


@pytest.mark.slow
def test_a_yaw_rate_limit_far_below_the_commands_fastest_spike_is_found():
    """A closed-loop command's fastest step is a noise spike tens of times its typical fast rate;
    a search starting at 2 % of that spike could not reach the truth's 0.8 /s."""
    doc = _diagnose({"rate_limit": {"axis": "yaw", "rate_per_s": 0.8}}, seed=43)
    found = _found(doc)
    assert doc["verdict"] == "mismatch", (doc["verdict"], found)
    assert list(found) == ["rate_limit[axis=yaw]"], found
    assert found["rate_limit[axis=yaw]"]["rate_per_s"] == pytest.approx(0.8, rel=0.1)


@pytest.mark.slow
def test_ground_effect_gets_no_constant_story():
    """Ground effect (thrust up near the ground only) is imitated by a collective bias, a height
    lag and a thrust drift together; fitted apart on four parts of the flight those want values
    up to 8x apart, so no constant catalogue entry is the physics: ``unexplained``."""
    doc = _diagnose({"ground_effect": {"rotor_radius_m": 0.15}}, seed=50, duration_s=75,
                    maneuver_kw={"base_height_m": 0.6, "low_height_m": 0.15})
    assert doc["verdict"] == "unexplained", (doc["verdict"], _found(doc), doc["consistency"])
    assert doc["consistency"]["inconsistent"] and doc["unexplained"]["parameters_change"]


@pytest.mark.slow
def test_a_negligible_timing_tweak_outdoes_a_drag_on_a_clean_chirp_flight():
    """A development twin of the concealed set's one clean false alarm (a 250 Hz chirp flight): a
    roll drag fitted the record (BIC drop 61), a 0.7 ms delay tweak on roll and pitch fitted it
    better while changing the prediction by 0.5 %: nothing is missing."""
    from benchmarks.vehicletruth import dev_twins

    spec = next(s for s, _ in dev_twins(9) if s.name == "dev9_vt013")
    rec = simulate(spec)
    doc = diagnose(card_from_meta(rec.meta, rec.columns), signals_of(rec)).to_json()
    assert doc["verdict"] == "no_missing_physics", (_found(doc), doc["candidates"][:3])
    assert any(c["status"] == "negligible_rival" for c in doc["candidates"])


def test_a_deadzone_is_scored_on_the_band_the_truth_applies():
    # the truth's width is the total dead band, the diagnosis' the half band: 0.005 is right
    # for the truth's 0.01, and 0.01 (twice the band the truth zeroes) is not
    from benchmarks.diagnose_vehicle import _param_ok

    truth = {"axis": "yaw", "width": 0.01}
    assert _param_ok("deadzone", truth, {"axis": "yaw", "width": 0.0051}) == (True, pytest.approx(2.0))
    assert not _param_ok("deadzone", truth, {"axis": "yaw", "width": 0.01})[0]
    assert truth["width"] == 0.01  # the spec is not changed by scoring it


@pytest.mark.slow
def test_a_bent_motor_mount_imitated_by_three_entries_is_unexplained():
    """A motor mount bent 1.5 deg (a yaw torque following that motor's thrust) is imitated by a
    yaw bias, a yaw gain and another motor a hair stronger; what they leave on psi is a few
    tenths of a percent of its motion but as large as the sensor's noise: not the whole story."""
    doc = _diagnose({"bent_motor_mount": {"motor": 2, "tilt_rad": math.radians(1.5)}}, seed=60,
                    duration_s=60)
    assert doc["verdict"] == "unexplained", (_found(doc), doc["residual_structure"])
    u = doc["unexplained"]
    assert u["story_incomplete"] and u["axis"] == "yaw"
    assert u["amplitude"] >= doc["settings"]["story_amplitude"] and u["z"] > u["threshold"]


@pytest.mark.slow
def test_a_yaw_gyro_bias_is_measured_while_the_yaw_fusion_is_still_settling():
    """The truth's BNO055-like fusion starts with the flight: the fused yaw's offset from a yaw
    gyro bias builds over tens of seconds (tau 10 s).  Taking it as settled read the bias 10 %
    low; fitting how far from settled it began reads it within a few percent."""
    doc = _diagnose({"gyro_bias": {"p": 0.0, "q": 0.0, "r": 0.015}}, seed=70, duration_s=60)
    found = _found(doc)
    assert list(found) == ["gyro_bias"], found
    assert found["gyro_bias"]["r"] == pytest.approx(0.015, rel=0.04)
    fitted = next(e for e in doc["effects"] if e["name"] == "gyro_bias")["evidence"]["fitted_with"]
    assert fitted["fusion_yaw_s"] == pytest.approx(1.0 / FUSION_WC_YAW, rel=0.15)
    assert fitted["fusion_yaw_unsettled"] > 0.3  # it began far from settled, as the truth did


@pytest.mark.slow
def test_a_roll_stands_bearing_friction_on_a_chirp_is_friction_alone():
    """The truth's bearing sticks at every reversal (Karnopp).  A smoothed friction let the
    replayed stand creep there, more as the chirp's reversals came faster, and a thrust drift
    came with the friction to make up for it; with sticking, the friction alone and its level."""
    doc = _diagnose({"coulomb_friction": {"axis": "roll", "level": 0.15}}, seed=80,
                    duration_s=40, style="open_chirp", kind="stand_roll")
    found = _found(doc)
    assert list(found) == ["coulomb_friction[axis=roll]"], found
    assert found["coulomb_friction[axis=roll]"]["level"] == pytest.approx(0.15, rel=0.05)
