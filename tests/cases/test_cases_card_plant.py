"""A model card (as bench diagnose writes them) flies as a case's plant, effects included."""

import yaml

from bench.cases.runner import run_case

# eq. (28) as a state-space card with the outputs the roll loop measures
CARD = {
    "kind": "state_space", "name": "roll_axis", "input": "tau_x_cmd", "output": ["phi", "p"],
    "A": [[0, 1, 0], [0, 0, 1], [0, 0, -15.36]], "B": [[0], [0], [2687]],
    "C": [[1, 0, 0], [0, 1, 0]], "D": [[0], [0]],
}


def _fly(make_case, tmp_path, card: dict, name: str):
    card_file = tmp_path / f"{name}.yaml"
    card_file.write_text(yaml.safe_dump(card))
    case = make_case("roll_lqg", tmp_path / f"case_{name}.yaml", plant={"card": str(card_file)},
                     duration_s=4.0)
    return run_case(case, record=False, write_json=False)


def test_linear_card_plant_meets_the_roll_spec_like_the_fmu(make_case, tmp_path):
    res = _fly(make_case, tmp_path, CARD, "nominal")
    assert res.verdict == "pass"
    # the linear model is the FMU's linearisation: same step response to a fraction of a percent
    assert abs(res.metrics["overshoot_pct"] - 3.90) < 0.1


def test_augmented_card_effect_changes_the_flight(make_case, tmp_path):
    # 100 ms of extra input delay the design does not know about: the headline design fails
    augmented = {**CARD, "effects": [{"name": "input_delay", "parameters": {"delay_s": 0.1}}]}
    res = _fly(make_case, tmp_path, augmented, "delayed")
    assert res.verdict == "fail"
    assert res.metrics["overshoot_pct"] > 5.0
