"""Whole-vehicle diagnosis on closed-loop multi-axis flights of bench's own vehicle model.

These records come from bench/plants/vehicle_model.py itself (tests/diagnose/flights.py), so
they check the replay and the selection for self-consistency; the independent truth
(benchmarks.vehicletruth) is used by test_vehicle_truth.py and the benchmark.
"""

import csv
import json
from dataclasses import replace
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from flights import Q16, flight

from bench.cli import main
from bench.diagnose import vehicle_select
from bench.diagnose.vehicle_core import diagnose_vehicle
from bench.diagnose.vehicle_replay import VehicleReplay, prepare_vehicle_record
from bench.plants import vehicle_model as vm
from bench.plants.cards import ModelCard, load_card

SCHEMA = json.loads((Path(__file__).parents[2] / "docs/schemas/diagnose_output.schema.json").read_text())
#: the flights' own sensors: BNO055 1/16 deg Euler steps (a card that omits them gets them
#: reported as output quantisation, test_cli_vehicle_card_json_report_and_corrected_vehicle)
CARD = ModelCard(kind="vehicle", name="paper_quad", output=list(vm.OUTPUTS),
                 sensors={o: {"quantization": Q16} for o in ("phi", "theta", "psi")})


def _found(doc):
    return {e["evidence"]["label"]: e["parameters"] for e in doc["effects"]}


def test_clean_multi_axis_flight_has_no_missing_physics():
    """All axes stepped at once: the coupling is in the nominal vehicle, not a false alarm."""
    doc = diagnose_vehicle(CARD, flight(duration_s=20, seed=21)).to_json()
    jsonschema.validate(doc, SCHEMA)
    assert doc["verdict"] == "no_missing_physics", doc["effects"]
    assert not doc["residual_structure"]["unexplained"]


def test_windows_do_not_absorb_a_torque_bias():
    """Each window's free state spans what a wrong initial state can do (1, t per axis), not
    the t^2 of a constant torque: a CG offset stays in the nominal residual."""
    sig = flight(vm.Effects(cg=(0.0, 0.004)), duration_s=10, seed=3)
    r = VehicleReplay(CARD, prepare_vehicle_record(sig, CARD))
    R = r.residuals([r.base, vm.Effects(cg=(0.0, 0.004))])
    sse = r.sse_outputs(R)
    i = r.names.index("p")
    noise = r.floor[i] ** 2 * r.n_used
    assert sse[1, i] < 1.3 * noise  # the true vehicle: noise
    assert sse[0, i] > 20 * noise  # the nominal one: the bias is not absorbed


def test_weak_motor_is_named_with_its_index():
    doc = diagnose_vehicle(CARD, flight(vm.Effects(efficiency=(1, 1, 0.88, 1)), duration_s=20,
                                        seed=22)).to_json()
    assert doc["verdict"] == "mismatch"
    found = _found(doc)
    assert list(found) == ["motor_efficiency[motor=3]"]
    assert abs(found["motor_efficiency[motor=3]"]["efficiency"] - 0.88) < 0.01
    f = doc["fit"]["outputs"]["phi"]
    assert f["free_run_before"] < 50 < 95 < f["free_run_after"]  # visible where a user looks


def test_modelled_delay_is_refitted_from_the_card():
    """The card's 60 ms (the vehicle file's) is searched again and reported when it moved."""
    sig = flight(duration_s=20, seed=23, delay_s=(0.0, 0.09, 0.06, 0.06))
    doc = diagnose_vehicle(CARD, sig).to_json()
    found = _found(doc)
    assert list(found) == ["input_delay[axis=roll]"], doc["effects"]
    assert abs(found["input_delay[axis=roll]"]["delay_s"] - 0.09) < 0.005
    ev = doc["effects"][0]["evidence"]
    assert ev["modelled"] == 0.06 and "the card models 60 ms" in ev["summary"]


def test_estimate_at_its_search_bound_is_refused(monkeypatch):
    """A motor that would need 0.85 searched down to 0.9 only: the fit improves a lot, but an
    estimate on its search bound says the effect does not fit -- it is never reported."""
    entries = vehicle_select.vehicle_entries

    def narrowed(r):  # motor 2's efficiency only, searched down to 0.9
        return [replace(e, lo=(0.9,)) for e in entries(r) if e.label == "motor_efficiency[motor=2]"]

    monkeypatch.setattr(vehicle_select, "vehicle_entries", narrowed)
    sig = flight(vm.Effects(efficiency=(1, 0.85, 1, 1)), duration_s=15, seed=24)
    doc = diagnose_vehicle(CARD, sig, effects=["motor_efficiency"]).to_json()
    assert doc["effects"] == []
    at = [c for c in doc["candidates"] if c["effects"] == ["motor_efficiency[motor=2]"]]
    assert at and at[0]["status"] == "at_bound" and at[0]["delta_bic"] > 100  # strongly "supported"
    assert doc["verdict"] == "unexplained"  # and what is left is structured


def _write_csv(sig, path):
    names = list(sig.columns)
    t = sig[names[0]][0]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time"] + names)
        for k in range(t.size):
            w.writerow([repr(float(t[k]))] + [repr(float(sig[n][1][k])) for n in names])
    return path


@pytest.mark.slow
def test_cli_vehicle_card_json_report_and_corrected_vehicle(tmp_path, capsys):
    """`bench diagnose --model vehicle.yaml`: schema-valid JSON, the summary with both fits,
    `-o` a vehicle card with the found effects that loads and flies as a Block."""
    sig = flight(vm.Effects(efficiency=(1, 1, 1, 0.9)), duration_s=15, seed=25,
                 delay_s=(0.0, 0.06, 0.06, 0.08))
    data = _write_csv(sig, tmp_path / "flight.csv")
    card = tmp_path / "quad.yaml"
    card.write_text("kind: vehicle\nname: quad\noutput: [phi, theta, psi, p, q, r, acc_x, acc_y, "
                    "acc_z, height]\n")
    out = tmp_path / "corrected.yaml"
    rep = tmp_path / "rep"
    code = main(["diagnose", "--model", str(card), "--data", str(data), "--json", "-o", str(out),
                 "--report", str(rep)])
    io = capsys.readouterr()
    assert code == 0, io.err
    doc = json.loads(io.out)
    jsonschema.validate(doc, SCHEMA)
    # the card states no sensors: the record's own 1/16 deg Euler steps are found too
    assert set(_found(doc)) == {"motor_efficiency[motor=4]", "input_delay[axis=yaw]",
                                "quantization[output=phi]", "quantization[output=theta]",
                                "quantization[output=psi]"}
    assert "free run" in io.err and "the card models 60 ms" in io.err
    fixed = load_card(out)
    assert fixed.overrides["delay_s"]["yaw"] == pytest.approx(0.08, abs=0.005)
    assert [(e.name, e.parameters["motor"]) for e in fixed.effects
            if e.name == "motor_efficiency"] == [("motor_efficiency", 4)]
    assert {e.parameters["output"] for e in fixed.effects if e.name == "quantization"} == \
        {"phi", "theta", "psi"}  # the record's own 1/16 deg steps
    assert (rep / "index.html").read_text().count("data:image/png;base64") >= 2


def test_entries_the_record_cannot_tell_apart_count_once_and_are_named_equivalent():
    from bench.diagnose.vehicle_select import _distinct

    class E:
        def __init__(self, name):
            self.name = name

    by_label = {"lag[m1]": E("motor_lag"), "lag[m2]": E("motor_lag"), "drag": E("drag"),
                "eff[m1]": E("motor_efficiency")}
    lin = {"lag[m1]": (0.0, None, 5.0), "lag[m2]": (0.0, None, 5.0 * (1 + 1e-9)),
           "drag": (0.0, None, 5.0), "eff[m1]": (0.0, None, 4.0)}
    ranked = [(100.0, "lag[m1]", np.array([0.3])), (100.0, "lag[m2]", np.array([0.3])),
              (100.0, "drag", np.array([0.3])), (100.0, "eff[m1]", np.array([0.3]))]
    equivalent = {}
    kept = _distinct(ranked, lin, by_label, equivalent)
    # the same kind with the same screen is one candidate; another kind, or another
    # sensitivity, is not
    assert [x[1] for x in kept] == ["lag[m1]", "drag", "eff[m1]"]
    assert equivalent == {"lag[m1]": ["lag[m2]"]}


def test_a_limit_searched_on_a_geometric_grid_is_at_its_bound_on_that_scale():
    from bench.diagnose.vehicle_catalogue import Entry

    rate = Entry("rate_limit", ("axis", "yaw"), ("rate_per_s",), (0.02,), (50.0,),
                 ((False, False),), (np.inf,), (0.0,), smooth=False, grid_n=12)
    # 0.8 /s is 40 x the search's start and far inside its three decades (in rad/s it lies
    # within 2 % of the range: the linear rule refused the truth's yaw rate limit)
    assert not rate.at_bound([0.8])
    assert rate.at_bound([0.0203]) and rate.at_bound([49.0])
    lag = Entry("actuator_lag", ("axis", "yaw"), ("tau_s",), (0.0,), (0.5,), ((True, False),),
                (0.0,), (0.005,))
    assert lag.at_bound([0.495]) and not lag.at_bound([0.4])


def test_a_set_outdone_by_negligible_adjustments_is_not_missing_physics():
    """A 0.7 ms delay tweak (negligible) that fits a clean chirp flight better than a roll drag
    makes the drag no evidence; a set that beats every such rival stands."""
    from bench.diagnose.vehicle_select import VCandidate, _negligible_rival

    class E:
        nuisance = False
        k = 1

        def __init__(self, label):
            self.label = label

    def cand(labels, bic, status, relevance):
        return VCandidate(tuple(E(x) for x in labels), (), np.zeros(1), bic=bic, status=status,
                          relevance=relevance, valid=status == "valid")

    drag = cand(["drag[roll]"], -61.0, "valid", {"drag[roll]": 0.026})
    delays = cand(["delay[roll]", "delay[pitch]"], -176.0, "negligible",
                  {"delay[roll]": 0.005, "delay[pitch]": 0.004})
    assert _negligible_rival(drag, [drag, delays]) is delays
    # the same drag where it explains far more than the tweak: it stands
    strong = cand(["drag[roll]"], -5000.0, "valid", {"drag[roll]": 0.3})
    assert _negligible_rival(strong, [strong, delays]) is None
    # a rival must consist of part of the set plus negligible members only: a relevant member
    # outside the set is another story (the selection's job), not a negligible adjustment
    other = cand(["delay[roll]", "gain[yaw]"], -300.0, "negligible",
                 {"delay[roll]": 0.005, "gain[yaw]": 0.2})
    assert _negligible_rival(drag, [drag, other]) is None
    # the set plus a negligible extra is no rival of the set
    extra = cand(["drag[roll]", "delay[roll]"], -80.0, "negligible",
                 {"drag[roll]": 0.03, "delay[roll]": 0.005})
    assert _negligible_rival(drag, [drag, extra]) is None


def test_a_set_that_leaves_structure_as_large_as_the_noise_is_not_the_whole_story():
    """A significant residual structure with an rms of the sensor's noise marks a found set as
    incomplete, however small its share of the output's motion; a significant but faint one,
    or a loud but insignificant one, does not."""
    from bench.diagnose.vehicle_core import STORY_AMPLITUDE, incomplete_story

    def out(z, amplitude, share=0.004):
        return {"z": z, "amplitude": amplitude, "share": share, "signal": "acc_z (predicted)",
                "correlation": 0.2, "axis": "yaw"}

    loud = {"per_output": {"psi": out(30.0, 1.05), "phi": out(16.0, 0.22), "r": out(9.0, 0.7)}}
    got = incomplete_story(loud)
    assert got["output"] == "psi" and got["amplitude"] == 1.05  # the loudest, not the first
    assert incomplete_story({"per_output": {"phi": out(16.0, 0.22)}}) is None  # faint
    assert incomplete_story({"per_output": {"phi": out(5.0, 3.0)}}) is None  # not significant
    assert incomplete_story({"per_output": {"phi": out(9.0, STORY_AMPLITUDE)}})["output"] == "phi"
