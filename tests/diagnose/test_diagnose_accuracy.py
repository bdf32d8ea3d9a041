"""Deterministic accuracy on records that are NOT in the concealed benchmark set."""

import pytest

from bench.diagnose.core import diagnose
from benchmarks.truthsim import TruthSpec


def test_60ms_delay_found_within_5ms(roll_card, record):
    sig = record(TruthSpec("a", "test", 4201, {"input_delay": 0.06}, duration_s=30.0))
    doc = diagnose(roll_card, sig).to_json()
    assert doc["verdict"] == "mismatch"
    assert [e["name"] for e in doc["effects"]] == ["input_delay"]
    assert abs(doc["effects"][0]["parameters"]["delay_s"] - 0.06) <= 0.005
    assert doc["effects"][0]["delta_bic"] > 10
    assert doc["nrmse_after"] < 0.5 * doc["nrmse_before"]
    assert doc["windows"], "a delay this size must exceed the noise floor somewhere"


def test_clean_record_gives_no_missing_physics(roll_card, record):
    sig = record(TruthSpec("b", "test", 4202, {}, noise="paper", duration_s=30.0))
    doc = diagnose(roll_card, sig).to_json()
    assert doc["verdict"] == "no_missing_physics"
    assert doc["effects"] == [] and doc["alternatives"] == []
    assert doc["nrmse_after"] == doc["nrmse_before"]
    assert doc["residual_checks"]["before"]["autocorr_outside"] <= 3


def test_lag_vs_delay_low_excitation_is_indistinguishable(roll_card, record):
    # a slow sine, a filtered feedback (little command noise) and the paper's R on the log:
    # nothing but the sine's initial step excites above ~10 rad/s.  (Seed 4203's larger initial
    # step does separate them -- correctly reported as a delay -- so this is not every seed.)
    spec = TruthSpec("c", "test", 4207, {"input_delay": 0.06}, noise="paper", reference="slow",
                     feedback_noise="low", duration_s=40.0)
    doc = diagnose(roll_card, record(spec)).to_json()
    assert doc["verdict"] == "indistinguishable"
    names = {e["name"] for e in doc["effects"]} | {x["name"] for a in doc["alternatives"]
                                                   for x in a["effects"]}
    assert {"input_delay", "actuator_lag"} <= names
    assert all(a["bic_gap"] >= 0 for a in doc["alternatives"])


@pytest.mark.slow
def test_delay_and_lag_fitted_jointly(roll_card, record):
    # the notes' trap: a delay-only fit reports ~109 ms here
    spec = TruthSpec("d", "test", 4204, {"input_delay": 0.06, "actuator_lag": 15.0}, duration_s=30.0)
    doc = diagnose(roll_card, record(spec)).to_json()
    assert doc["verdict"] == "mismatch"
    found = {e["name"]: next(iter(e["parameters"].values())) for e in doc["effects"]}
    assert set(found) == {"input_delay", "actuator_lag"}
    assert abs(found["input_delay"] - 0.06) <= 0.005
    assert abs(found["actuator_lag"] - 15.0) <= 1.5
    single = [c for c in doc["candidates"] if c["effects"] == ["input_delay"]][0]
    assert single["parameters"]["input_delay"] > 0.08  # what a delay-only fit would have said


def test_bias_compensated_by_the_integrator_is_not_absorbed(roll_card, record):
    # the PI loop hides the bias in its command; a too-rich window basis would absorb it
    sig = record(TruthSpec("e", "test", 4205, {"input_bias": 0.01}, duration_s=20.0))
    doc = diagnose(roll_card, sig, effects=["input_bias", "gain_error", "input_delay"]).to_json()
    assert [e["name"] for e in doc["effects"]] == ["input_bias"]
    assert abs(doc["effects"][0]["parameters"]["bias"] - 0.01) <= 0.001


def test_state_space_card_with_two_outputs(record):
    """Angle and rate replayed jointly (one free initial state per window for both)."""
    from bench.plants.cards import ModelCard

    card = ModelCard(kind="state_space", input="u", output=["roll", "rate"],
                     A=[[0, 1, 0], [0, 0, 1], [0, 0, -15.36]], B=[[0], [0], [2687.0]],
                     C=[[1, 0, 0], [0, 1, 0]])
    sig = record(TruthSpec("f", "test", 4206, {"input_delay": 0.05}, duration_s=20.0))
    doc = diagnose(card, sig, effects=["input_delay", "actuator_lag", "gain_error"]).to_json()
    assert doc["verdict"] == "mismatch"
    assert [e["name"] for e in doc["effects"]] == ["input_delay"]
    assert abs(doc["effects"][0]["parameters"]["delay_s"] - 0.05) <= 0.005
    assert len(doc["record"]["noise_sigma"]) == 2


@pytest.mark.slow
def test_burst_is_located_in_time_and_tagged_with_its_regime(roll_card, record):
    spec = TruthSpec("g", "test", 5701, {"saturation": 0.05}, reference="burst", duration_s=60.0,
                     burst=(20.0, 24.0))
    doc = diagnose(roll_card, record(spec), effects=["saturation", "rate_limit", "gain_error"]).to_json()
    assert [e["name"] for e in doc["effects"]] == ["saturation"]
    assert abs(doc["effects"][0]["parameters"]["limit"] - 0.05) <= 0.005
    assert doc["windows"] and all(19.5 <= w["t0"] and w["t1"] <= 25.0 for w in doc["windows"])
    assert any("|u| near its extreme" in w["regime"] for w in doc["windows"])


def test_high_snr_lag_gets_no_sub_percent_companion(roll_card, record):
    # an 8 rad/s lag makes the loop swing 300x the noise; the truth simulator's 1 ms actuator
    # update then leaves a tiny misfit that a 0.35 % gain error (or 0.03 1/s of damping) "fits"
    # with huge BIC support.  Such effects are within the nominal model's accuracy.
    doc = diagnose(roll_card, record(TruthSpec("h", "test", 4501, {"actuator_lag": 8.0},
                                               duration_s=20.0))).to_json()
    assert doc["verdict"] == "mismatch"
    assert [e["name"] for e in doc["effects"]] == ["actuator_lag"]
    assert abs(doc["effects"][0]["parameters"]["cutoff_rad_s"] - 8.0) <= 0.08
    pair = [c for c in doc["candidates"] if c["effects"] == ["actuator_lag", "gain_error"]][0]
    assert abs(pair["parameters"]["gain_error"] - 1.0) < 0.01 and pair["delta_bic"] > 1000
    assert not pair["valid"]


def test_relevance_is_the_share_of_the_signal_an_effect_changes(roll_card, record):
    from bench.diagnose.replay import Replay, prepare_record
    from bench.diagnose.select import Candidate, relevance

    sig = record(TruthSpec("i", "test", 4502, {}, duration_s=10.0))
    r = Replay(roll_card.linear_model(), prepare_record(sig, "u", ["roll"]))

    def rel(factor):
        return relevance(r, Candidate(("gain_error",), {"gain_error": factor}, 0.0, 0.0, 0.0),
                         "gain_error")

    # a gain error changes the forced part of the response by its size; the window's own
    # free response adds to the signal, so the share is at most the gain error
    assert 0.002 < rel(1.005) <= 0.005
    assert rel(1.01) == pytest.approx(2 * rel(1.005), rel=1e-6)


def test_quantiser_found_without_a_gain_companion(roll_card, record):
    # with a coarse step search the quantiser's levels were off by 1e-4 and a 0.08 % gain
    # error got "support" by realigning them
    doc = diagnose(roll_card, record(TruthSpec("j", "test", 209107, {"quantization": 0.015}))).to_json()
    assert [e["name"] for e in doc["effects"]] == ["quantization"]
    assert abs(doc["effects"][0]["parameters"]["step"] - 0.015) <= 1e-4


def test_effects_rejected_on_heldout_do_not_make_a_tie(roll_card, record):
    # the pair (bias, quantization) wins in-sample, the held-out check drops quantization: the
    # pair must not then come back as an "alternative" to the bias alone
    doc = diagnose(roll_card, record(TruthSpec("k", "test", 209101, {"input_bias": 0.015}))).to_json()
    assert doc["verdict"] == "mismatch"
    assert [e["name"] for e in doc["effects"]] == ["input_bias"]
    assert doc["alternatives"] == []


def test_a_wrong_motor_pole_is_named_as_such_not_as_lag_plus_gain(roll_card, record):
    # the card says w_m = 15.36 rad/s, the vehicle's motor is at 12: without pole_error in the
    # catalogue this came out as a 76 rad/s actuator lag plus a 0.96 gain error
    doc = diagnose(roll_card, record(TruthSpec("l", "test", 4701, {"pole_error": 12.0 / 15.36},
                                               duration_s=30.0))).to_json()
    assert doc["verdict"] == "mismatch"
    assert [e["name"] for e in doc["effects"]] == ["pole_error"]
    assert abs(doc["effects"][0]["parameters"]["factor"] - 12.0 / 15.36) < 0.02
    assert "not missing physics: the model's pole at 15.36 rad/s is at 12." in \
        doc["effects"][0]["evidence"]["summary"]


@pytest.mark.slow
def test_a_wrong_motor_pole_and_a_delay_are_fitted_jointly(roll_card, record):
    doc = diagnose(roll_card, record(TruthSpec("m", "test", 4706, {"pole_error": 0.8, "input_delay": 0.05},
                                               duration_s=30.0))).to_json()
    found = {e["name"]: next(iter(e["parameters"].values())) for e in doc["effects"]}
    assert set(found) == {"pole_error", "input_delay"}
    assert abs(found["input_delay"] - 0.05) <= 0.005 and abs(found["pole_error"] - 0.8) < 0.02


def test_a_bias_larger_than_the_command_excursion_is_in_range(roll_card, record):
    # the loop holds the command's median at -bias with small excursions about it; a bias
    # range scaled by the excursion stopped at 0.0143 and a spurious deadzone took up the rest
    doc = diagnose(roll_card, record(TruthSpec("n", "test", 609101, {"input_bias": 0.015}))).to_json()
    assert [e["name"] for e in doc["effects"]] == ["input_bias"]
    assert abs(doc["effects"][0]["parameters"]["bias"] - 0.015) < 0.0003


@pytest.mark.parametrize("seed,level,noise", [(4801, 2.0, "light"), (4804, 5.0, "paper")])
def test_coulomb_friction_with_sticking_is_found(roll_card, record, seed, level, noise):
    # the loop hunts in stick-slip; friction from the sign of a fitted rate averaged away
    # where the body stuck, and these records came out as deadzone + damping or + gain
    doc = diagnose(roll_card, record(TruthSpec("o", "test", seed, {"coulomb_friction": level},
                                               noise=noise))).to_json()
    assert doc["verdict"] == "mismatch"
    assert [e["name"] for e in doc["effects"]] == ["coulomb_friction"]
    assert abs(doc["effects"][0]["parameters"]["level"] - level) < 0.02 * level
