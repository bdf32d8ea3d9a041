"""``bench diagnose ... --recheck testcases/``: fly the cases of the diagnosed vehicle again on the
corrected vehicle and say which spec verdicts and metrics change.

Usage::

    rows = recheck(corrected_card_path, nominal_card, "testcases/")
    for line in summary(rows): print(line)

Which cases: those whose plant is the quadrotor (FMU or Python plant) flying the vehicle file the
diagnosed card names (the paper's when neither says).  Each is run as it stands and then with its
plant replaced by the corrected vehicle card (``plant: {card: ...}``, which a case accepts; its
vehicle file and delays come from the card).  A case that states its own command delay keeps it
unless the diagnosis moved a delay: then the corrected vehicle's delays fly (the record said
what the delay is).  Nothing is recorded or written; the cases' files are read only.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from bench.cases.runner import run_case
from bench.cases.schema import PlantSpec, load_case, resolve
from bench.errors import BenchError, ConfigError
from bench.plants.cards import ModelCard, load_card, write_card
from bench.vehicle import DEFAULT_PARAMS


def _vehicle_file(path) -> Path:
    return Path(path).resolve() if path else DEFAULT_PARAMS.resolve()


def flies_vehicle(case, case_file, vehicle: Path) -> bool:
    """The case's plant is the quadrotor on ``vehicle``."""
    plant = case.plant
    if not (plant.fmu or plant.python == "quadrotor"):
        return False
    mine = _vehicle_file(resolve(plant.params, case_file) if plant.params else None)
    return mine == vehicle and not plant.overrides


def recheck(corrected: Path, nominal: ModelCard, folder) -> list[dict]:
    """Run every case in ``folder`` that flies ``nominal``'s vehicle, as it is and on the
    ``corrected`` vehicle card; one dict per case (see :func:`summary`)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"--recheck {folder}: expected a folder of test cases")
    fixed = load_card(corrected)
    if fixed.kind != "vehicle":
        raise ConfigError("--recheck: the corrected model is not a vehicle card (recheck flies the "
                          "cases of a vehicle; give --model a card of kind: vehicle)")
    path = nominal.vehicle
    if path and not Path(path).is_absolute() and nominal._path is not None:
        path = nominal._path.parent / path
    vehicle = _vehicle_file(path)
    moved_delay = "delay_s" in fixed.overrides and fixed.overrides["delay_s"] != \
        nominal.overrides.get("delay_s")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for case_file in sorted(folder.glob("*.yaml")):
            row = _one(case_file, fixed, corrected, vehicle, moved_delay, tmp)
            if row is not None:
                rows.append(row)
    return rows


def _one(case_file: Path, fixed: ModelCard, corrected, vehicle: Path, moved_delay: bool, tmp):
    """Run one case as it is and on the corrected vehicle (None: it does not fly the vehicle)."""
    try:
        case = load_case(case_file)
    except BenchError:
        return None  # not a case (the spec table, a system)
    if not flies_vehicle(case, case_file, vehicle):
        return None
    card_path = Path(corrected).resolve()
    if moved_delay:  # a case's delay blocks take whole master steps: the record's delays
        # rounded to this case's step
        step = case.step_s
        rounded = {k: round(round(float(v) / step) * step, 9)
                   for k, v in fixed.overrides["delay_s"].items()}
        veh = fixed.vehicle
        if veh and not Path(veh).is_absolute() and fixed._path is not None:
            veh = str((fixed._path.parent / veh).resolve())
        copy = fixed.model_copy(update={"overrides": {**fixed.overrides, "delay_s": rounded},
                                        "vehicle": veh})
        card_path = write_card(copy, Path(tmp) / f"{case_file.stem}_vehicle.yaml")
    swapped = case.model_copy(update={"plant": PlantSpec(card=str(card_path),
                                                           rig=case.plant.rig),
                                      "delay_s": "paper" if moved_delay else case.delay_s,
                                      "variants": []})
    row = {"case": case.name, "file": str(case_file)}
    try:
        before = run_case(case_file, case=case.model_copy(update={"variants": []}),
                          record=False, write_json=False)
        after = run_case(case_file, case=swapped, record=False, write_json=False)
    except BenchError as exc:
        row["error"] = str(exc)
        return row
    row["before"] = _brief(before)
    row["after"] = _brief(after)
    row["changed"] = [m for m, s in row["after"]["specs"].items()
                      if s["verdict"] != row["before"]["specs"].get(m, {}).get("verdict")]
    return row


def _brief(result) -> dict:
    return {"verdict": result.verdict,
            "specs": {s["metric"]: {"value": s["value"], "verdict": s["verdict"]}
                      for s in result.specs}}


def _fmt(metric: str, v) -> str:
    if v is None:
        return "-"
    unit = " s" if metric.endswith("_s") else " %" if metric.endswith("_pct") else ""
    return f"{v:.3g}{unit}"


def summary(rows: list[dict]) -> list[str]:
    """One line per case ("roll_lqg: pass -> fail; settling_time_s 0.668 s -> 0.912 s (fail)")."""
    out = []
    for r in rows:
        if "error" in r:
            out.append(f"{r['case']}: could not fly: {r['error']}")
            continue
        b, a = r["before"], r["after"]
        moved = []
        for metric, s in a["specs"].items():
            s0 = b["specs"].get(metric, {})
            if s0.get("value") != s["value"] or s0.get("verdict") != s["verdict"]:
                mark = f" ({s0.get('verdict')} -> {s['verdict']})" if s0.get("verdict") != s["verdict"] \
                    else ""
                moved.append(f"{metric} {_fmt(metric, s0.get('value'))} -> "
                             f"{_fmt(metric, s['value'])}{mark}")
        head = f"{r['case']}: {b['verdict']} -> {a['verdict']}" if b["verdict"] != a["verdict"] \
            else f"{r['case']}: {a['verdict']} (unchanged)"
        out.append(head + ("; " + "; ".join(moved) if moved else ""))
    return out
