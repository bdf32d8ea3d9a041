"""The concealed set as frozen: every record flies, each effect shows, nothing moved since (slow).

A change to the simulator that alters any concealed record must not land: the set would no
longer be the one frozen before any diagnosis ran on it.  Add a new set instead.
"""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from benchmarks.vehicletruth import CONCEALED, simulate
from benchmarks.vehicletruth.spec import effect_items

FINGERPRINT = Path(__file__).with_name("concealed_fingerprint.json")


def fingerprint(rec) -> dict:
    """Per column: mean, standard deviation, first and last value."""
    return {k: [float(v.mean()), float(v.std()), float(v[0]), float(v[-1])] for k, v in rec.columns.items()}


@pytest.fixture(scope="module")
def records():
    return {spec.name: simulate(spec) for spec, _ in CONCEALED}


@pytest.mark.slow
def test_concealed_records_match_their_frozen_fingerprint(records):
    frozen = json.loads(FINGERPRINT.read_text())
    assert sorted(frozen) == sorted(s.name for s, _ in CONCEALED)
    for spec, _ in CONCEALED:
        got = fingerprint(records[spec.name])
        want = frozen[spec.name]
        assert sorted(got) == sorted(want), spec.name
        for k in want:
            np.testing.assert_allclose(got[k], want[k], rtol=1e-6, atol=1e-9, err_msg=f"{spec.name} {k}")


@pytest.mark.slow
def test_every_concealed_record_flies_and_each_effect_shows(records):
    """Each record is finite and above ground; each effect changes its record against the same
    flight without it (same seed, so the same noise): the effect is excited."""
    for spec, exp in CONCEALED:
        rec = records[spec.name]
        for k, v in rec.columns.items():
            assert np.all(np.isfinite(v)), (spec.name, k)
        if "height" in rec.columns:
            assert rec.columns["height"].min() > 0.1, spec.name
        if not spec.effects or exp.kind == "clean":
            continue
        base = simulate(replace(spec, effects={}))
        changed = [k for k in rec.columns if not k.startswith("ref_") and k != "time"
                   and not np.array_equal(rec.columns[k], base.columns[k])]
        # an unstated quantisation the device has anyway changes only what the card says
        only_card = all(n == "quantization" and p["step"] == spec.sensors.steps()[p["output"]]
                        for n, p in effect_items(spec.effects))
        assert changed or only_card, spec.name
