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
delay_s: paper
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
    case.write_text(CASE.format(root=ROOT, tmp=tmp_path))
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
