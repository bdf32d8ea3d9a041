"""Shared fixtures: records from the truth simulator with seeds *outside* the concealed set."""

import pytest

from bench.plants.cards import ModelCard
from benchmarks.truthsim import TruthSpec, simulate, simulate_signals, write_csv

ROLL_CARD = """kind: transfer_function
name: roll_axis
description: paper eq. 28 without the delay
input: u
output: roll
num: [2687.0]
den: [1.0, 15.36, 0.0, 0.0]
"""


@pytest.fixture
def roll_card():
    return ModelCard(kind="transfer_function", name="roll_axis", input="u", output="roll",
                     num=[2687.0], den=[1.0, 15.36, 0.0, 0.0])


@pytest.fixture
def record():
    """Simulate a TruthSpec into Signals (as the CSV/MCAP loader would return them)."""
    return simulate_signals


@pytest.fixture
def card_file(tmp_path):
    p = tmp_path / "roll.yaml"
    p.write_text(ROLL_CARD)
    return p


@pytest.fixture
def delay_csv(tmp_path):
    spec = TruthSpec("t_delay", "test", 4301, {"input_delay": 0.06}, duration_s=20.0)
    return write_csv(tmp_path / "delay.csv", simulate(spec))

