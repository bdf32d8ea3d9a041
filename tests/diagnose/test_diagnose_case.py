"""bench diagnose --case: a test case's plant and delay are the model; the record is its MCAP."""

import json
from pathlib import Path

import pytest

from bench.cli import main

ROOT = Path(__file__).parents[2]
CASE = """name: diag_roll
axis: roll
plant:
  python: linear_axis
controller: {root}/controllers/roll_lqg.yaml
delay_s: {delay}
sensors:
  rate_hz: 100
  seed: 7
  noise:
    angle: {{variance: 2.5e-4}}
    rate: {{variance: 5.0e-2}}
stimulus: {{kind: chirp, amplitude_deg: 8, f0_hz: 0.2, f1_hz: 3.0, duration_s: 14.0, time_s: 1.0}}
duration_s: 16.0
step_s: 0.001
specs: roll
record: diag_roll.mcap
"""

CARD = """kind: transfer_function
name: roll_no_delay
input: /controller:cmd
output: /sensor_angle:y
num: [2687.0]
den: [1.0, 15.36, 0.0, 0.0]
"""


@pytest.mark.slow
def test_case_record_against_its_own_model_and_a_card_without_the_delay(tmp_path, capsys):
    case = tmp_path / "case.yaml"
    case.write_text(CASE.format(root=ROOT, delay="paper"))
    from bench.cases.runner import run_case

    run_case(case, record=True, write_json=False, log_dir=tmp_path)
    mcap = tmp_path / "diag_roll.mcap"
    assert mcap.exists()
    capsys.readouterr()
    assert main(["diagnose", "--case", str(case), "--data", str(mcap), "--json"]) == 0
    own = json.loads(capsys.readouterr().out)
    assert own["verdict"] == "no_missing_physics"  # the case models its 60 ms delay itself
    card = tmp_path / "card.yaml"
    card.write_text(CARD)
    assert main(["diagnose", "--model", str(card), "--data", str(mcap), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["verdict"] == "mismatch"
    assert [e["name"] for e in doc["effects"]] == ["input_delay"]
    # record at 100 Hz; the controller's hold adds up to one sample of its own
    assert abs(doc["effects"][0]["parameters"]["delay_s"] - 0.06) <= 0.005


def test_a_delay_the_case_models_is_searched_again_and_reported_as_moved(tmp_path, capsys):
    """A vehicle whose delay is 90 ms against a case that models the paper's 60 ms: the case's
    delay is re-fitted from its value and reported as moved, not explained by another effect."""
    from bench.cases.runner import run_case

    real = tmp_path / "real.yaml"
    real.write_text(CASE.format(root=ROOT, delay=0.09))
    run_case(real, record=True, write_json=False, log_dir=tmp_path)
    case = tmp_path / "case.yaml"
    case.write_text(CASE.format(root=ROOT, delay="paper"))
    capsys.readouterr()
    assert main(["diagnose", "--case", str(case), "--data", str(tmp_path / "diag_roll.mcap"),
                 "--json"]) == 0
    io = capsys.readouterr()
    doc = json.loads(io.out)
    assert doc["verdict"] == "mismatch"
    (delay,) = doc["effects"]
    assert delay["name"] == "input_delay" and delay["evidence"]["modelled"] == 0.06
    # 100 Hz log: the controller's hold adds up to one sample of its own
    assert abs(delay["parameters"]["delay_s"] - 0.09) <= 0.005
    assert "the model has 60.0 ms; this record says" in io.err
