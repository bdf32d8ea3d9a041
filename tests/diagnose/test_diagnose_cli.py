"""bench diagnose end to end: JSON against the committed schema, augmented card, report, errors."""

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from bench.cli import main
from bench.plants.cards import card_block, load_card

SCHEMA = json.loads((Path(__file__).parents[2] / "docs/schemas/diagnose_output.schema.json").read_text())


def _run(capsys, *args):
    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_output_matches_schema_and_card_is_written(tmp_path, capsys, card_file, delay_csv):
    aug = tmp_path / "aug.yaml"
    rep = tmp_path / "rep"
    code, out, err = _run(capsys, "diagnose", "--model", str(card_file), "--data", str(delay_csv),
                          "--json", "-o", str(aug), "--report", str(rep),
                          "--effects", "input_delay,actuator_lag,gain_error")
    assert code == 0, err
    doc = json.loads(out)  # stdout is JSON only
    jsonschema.validate(doc, SCHEMA)
    assert doc["verdict"] == "mismatch"
    assert "verdict: mismatch" in err  # the human table goes to stderr
    card = load_card(aug)
    assert [e.name for e in card.effects] == ["input_delay"]
    assert abs(card.effects[0].parameters["delay_s"] - 0.06) < 0.005
    assert (rep / "index.html").read_text().count("data:image/png;base64") == 3
    assert (rep / "candidates.csv").exists()


def test_augmented_card_as_a_plant_reproduces_the_replay(tmp_path, card_file, delay_csv):
    """The written card, stepped as a bench Block on the master, equals the diagnosis' replay."""
    from bench.blocks.sources import Table
    from bench.cosim.master import simulate
    from bench.cosim.system import System
    from bench.diagnose.replay import Replay, prepare_record
    from bench.plants import lti
    from bench.signals import read_csv

    aug = tmp_path / "aug.yaml"
    text = card_file.read_text() + ("effects:\n- name: input_delay\n  parameters: {delay_s: 0.0375}\n"
                                    "- name: actuator_lag\n  parameters: {cutoff_rad_s: 12.0}\n"
                                    "- name: saturation\n  parameters: {limit: 0.02}\n"
                                    "- name: pole_error\n  parameters: {factor: 0.8}\n"
                                    "- name: viscous_damping\n  parameters: {coefficient: 1.5}\n")
    aug.write_text(text)
    card = load_card(aug)
    block = card_block("plant", aug)
    assert [p.name for p in block.inputs] == ["u"] and [p.name for p in block.outputs] == ["roll"]
    sysm = System(step_s=0.005)
    sysm.add(Table("src", path=str(delay_csv), column="u", interpolation="zoh"))
    sysm.add(block)
    sysm.connect("src.y", "plant.u")
    res = simulate(sysm, 5.0)
    y_block = res["plant.roll"]
    sig = read_csv(delay_csv)
    rec = prepare_record(sig, "u", ["roll"])
    r = Replay(lti.from_tf(card.num, card.den), rec)
    y_replay = r.forced(card.effect_values)[0][:y_block.size]
    assert np.max(np.abs(y_block - y_replay)) < 1e-9 * max(1.0, np.max(np.abs(y_replay)))


def test_augmented_card_with_friction_as_a_plant_reproduces_the_replay(tmp_path, card_file, delay_csv):
    """Coulomb friction with sticking: the Block steps the same Karnopp model as the replay."""
    from bench.blocks.sources import Table
    from bench.cosim.master import simulate
    from bench.cosim.system import System
    from bench.diagnose.replay import Replay, prepare_record
    from bench.plants import lti
    from bench.signals import read_csv

    aug = tmp_path / "aug.yaml"
    aug.write_text(card_file.read_text() + "effects:\n- name: coulomb_friction\n  parameters: {level: 6.0}\n"
                   "- name: viscous_damping\n  parameters: {coefficient: 0.8}\n"
                   "- name: input_delay\n  parameters: {delay_s: 0.02}\n")
    card = load_card(aug)
    sysm = System(step_s=0.005)
    sysm.add(Table("src", path=str(delay_csv), column="u", interpolation="zoh"))
    sysm.add(card_block("plant", aug))
    sysm.connect("src.y", "plant.u")
    y_block = simulate(sysm, 5.0)["plant.roll"]
    r = Replay(lti.from_tf(card.num, card.den), prepare_record(read_csv(delay_csv), "u", ["roll"]))
    y_replay = r.simulate(card.effect_values)[0][:y_block.size]
    without = r.forced(card.effect_values)[0][:y_block.size]
    assert np.max(np.abs(y_replay - without)) > 0.01  # friction does act on this record
    assert np.max(np.abs(y_block - y_replay)) < 1e-9 * max(1.0, np.max(np.abs(y_replay)))


def test_missing_column_is_one_line_exit_2(capsys, card_file, delay_csv):
    code, out, err = _run(capsys, "diagnose", "--model", str(card_file), "--data", str(delay_csv),
                          "--output", "rol")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "no signal 'rol'" in err and "did you mean 'roll'" in err


def test_bad_effect_key_names_file_and_line(tmp_path, capsys, card_file, delay_csv):
    bad = tmp_path / "bad.yaml"
    bad.write_text(card_file.read_text() + "effects:\n- name: input_delay\n  parameters: {delay: 0.06}\n")
    code, _, err = _run(capsys, "diagnose", "--model", str(bad), "--data", str(delay_csv))
    assert code == 2
    assert f"{bad}:" in err and "delay_s" in err and "Traceback" not in err


def test_pole_error_on_a_model_without_a_pole_to_move_names_file_and_line(tmp_path, capsys, delay_csv):
    bad = tmp_path / "integ.yaml"
    bad.write_text("kind: transfer_function\ninput: u\noutput: roll\nnum: [1.0]\nden: [1.0, 0.0, 0.0]\n"
                   "effects:\n- name: pole_error\n  parameters: {factor: 0.8}\n")
    code, _, err = _run(capsys, "diagnose", "--model", str(bad), "--data", str(delay_csv))
    assert code == 2
    assert f"{bad}:6: effects:" in err and "slowest stable real pole" in err and "Traceback" not in err


@pytest.mark.parametrize("args, msg", [
    ((), "exactly one of --model"),
    (("--effects", "input_dealy"), "did you mean 'input_delay'"),
])
def test_usage_errors(capsys, card_file, delay_csv, args, msg):
    base = ["diagnose", "--data", str(delay_csv)] + ([] if not args else ["--model", str(card_file)])
    code, _, err = _run(capsys, *base, *args)
    assert code == 2 and msg in err


def test_model_card_schema_class_is_exposed():
    from bench.plants.cards import ModelCard

    s = ModelCard.model_json_schema()
    assert set(s["properties"]["kind"]["enum"]) == {"transfer_function", "state_space", "fmu", "python",
                                                   "vehicle"}


def test_card_shape_errors_are_reported_with_the_file(tmp_path):
    from bench.errors import ConfigError

    bad = tmp_path / "ss.yaml"
    bad.write_text("kind: state_space\ninput: u\noutput: [a, b]\nA: [[0, 1], [0, 0]]\n"
                   "B: [[0], [1]]\nC: [[1, 0]]\n")
    with pytest.raises(ConfigError, match=r"ss.yaml.*C has 1 rows but 2 output names"):
        load_card(bad)
    typo = tmp_path / "typo.yaml"
    typo.write_text("kind: transfer_function\ninput: u\noutput: y\nnum: [1]\nden: [1, 1]\nefects: []\n")
    with pytest.raises(ConfigError, match=r"typo.yaml:6: unknown key 'efects' \(did you mean 'effects'\?\)"):
        load_card(typo)


def test_unsupported_python_plant_is_refused_in_one_line(tmp_path, capsys, delay_csv):
    card = tmp_path / "py.yaml"
    card.write_text("kind: python\nplant: some_rig\ninput: u\noutput: roll\n")
    code, _, err = _run(capsys, "diagnose", "--model", str(card), "--data", str(delay_csv))
    assert code == 2 and "not implemented" in err and err.count("\n") == 1


@pytest.mark.parametrize("plant", ["linear_axis", "quadrotor"])
def test_python_plant_cards_are_replayed_through_their_linearisation(tmp_path, capsys, delay_csv, plant):
    card = tmp_path / "py.yaml"
    card.write_text(f"kind: python\nname: roll\nplant: {plant}\nparameters: "
                    f"{{{'axis: roll' if plant == 'linear_axis' else ''}}}\n"
                    "input: tau_x_cmd\noutput: phi\n")
    aug = tmp_path / "aug.yaml"
    code, out, err = _run(capsys, "diagnose", "--model", str(card), "--data", str(delay_csv),
                          "--input", "u", "--output", "roll", "--json", "-o", str(aug),
                          "--effects", "input_delay,actuator_lag")
    assert code == 0, err
    doc = json.loads(out)
    assert [e["name"] for e in doc["effects"]] == ["input_delay"]
    assert abs(doc["effects"][0]["parameters"]["delay_s"] - 0.06) <= 0.005
    assert doc["model"]["linearize_s"] >= 0 and doc["model"]["states"] == 3
    written = load_card(aug)  # the linearisation, as a card a test case can fly
    assert written.kind == "state_space" and written.effects[-1].name == "input_delay"
    assert [p.name for p in card_block("plant", aug).inputs] == ["tau_x_cmd"]


def test_negligible_candidates_and_a_leftover_misfit_are_explained(tmp_path, capsys, card_file):
    from benchmarks.truthsim import TruthSpec, simulate, write_csv

    csv = write_csv(tmp_path / "lag8.csv", simulate(TruthSpec("h", "test", 4501, {"actuator_lag": 8.0},
                                                              duration_s=20.0)))
    rep = tmp_path / "rep"
    code, out, err = _run(capsys, "diagnose", "--model", str(card_file), "--data", str(csv),
                          "--json", "--report", str(rep),
                          "--effects", "actuator_lag,gain_error,input_delay")
    assert code == 0, err
    doc = json.loads(out)
    jsonschema.validate(doc, SCHEMA)
    assert [e["name"] for e in doc["effects"]] == ["actuator_lag"]
    pair = [c for c in doc["candidates"] if c["effects"] == ["actuator_lag", "gain_error"]][0]
    assert pair["status"] == "negligible" and pair["relevance"]["gain_error"] < 0.01
    assert "actuator_lag + gain_error" in err and "(negligible: < 1 % of the signal)" in err
    assert "note: the residual after the found effects is not white" in err
    assert "a misfit remains" in (rep / "index.html").read_text()
