"""Whole-vehicle diagnosis on the vehicle truth's records: the card a user would write, scoring.

    .venv/bin/python benchmarks/diagnose.py --vehicle            # the frozen CONCEALED set
    .venv/bin/python benchmarks/diagnose.py --vehicle --dev 1    # development twins (tune here)

The card comes from the record's sidecar (what the user knows: the vehicle file, the delays, the
BNO055's fusion rate and lag, the output steps they know) -- never from the hidden effects.
Scoring follows docs/vehicle_truth.md: ``no_missing_physics`` on clean records;
``mismatch`` with exactly the expected effects (names and motor/axis/output) on in-catalogue
ones, parameters within 10 % (delays +-5 ms; a vector's dominant component within 10 %, the
others within 10 % of its magnitude); a tie is right when ``indistinguishable`` lists the truth
among the tied sets (or ``mismatch`` names the truth alone); out of catalogue, ``unexplained`` or
naming only the acceptable nearest entries is right, any other claim is a confident wrong one.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from bench.diagnose.core import diagnose
from bench.diagnose.vehicle_core import incomplete_story
from bench.plants.cards import ModelCard
from bench.signals import Signals
from benchmarks.vehicletruth import simulate
from benchmarks.vehicletruth.spec import effect_items

ROOT = Path(__file__).resolve().parents[1]
OUTPUTS = ("phi", "theta", "psi", "p", "q", "r", "acc_x", "acc_y", "acc_z", "height")
COMMANDS = ("f_t_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd")
MOTORS = ("m1_cmd", "m2_cmd", "m3_cmd", "m4_cmd")
RIGS = {"flight": "free", "stand_roll": "roll", "stand_pitch": "pitch", "stand_yaw": "yaw",
        "stand_altitude": "altitude"}


def card_from_meta(meta: dict, columns) -> ModelCard:
    """The vehicle card a user writes from what the sidecar says they know."""
    nom = meta["nominal"]
    sens = nom.get("sensors", {})
    outs = [c for c in OUTPUTS if c in columns]
    motors = all(m in columns for m in MOTORS)
    inputs = list(MOTORS) if motors else [c for c in COMMANDS if c in columns]
    sensors: dict = {}
    euler = sens.get("euler") or {}
    for o in ("phi", "theta", "psi"):
        if o in outs and euler:
            sensors[o] = {"rate_hz": euler.get("rate_hz") if euler.get("held", True) else None,
                          "cutoff_rad_s": 1.0 / euler["fusion_lag_s"]
                          if euler.get("fusion_lag_s") else None}
    for col, step in (sens.get("quantization") or {}).items():
        if col in outs:
            sensors.setdefault(col, {})["quantization"] = float(step)
    delays = dict(nom.get("delay_s") or {})
    overrides = {"delay_s": {("altitude" if k == "collective" else k): float(v)
                             for k, v in delays.items()}} if delays else {}
    vehicle = nom.get("vehicle")
    if vehicle and not Path(vehicle).is_absolute():
        vehicle = str(ROOT / vehicle)
    return ModelCard(kind="vehicle", name=meta.get("name", "vehicle"), vehicle=vehicle,
                     overrides=overrides, rig=RIGS[meta.get("kind", "flight")], input=inputs,
                     output=outs, sensors=sensors)


def signals_of(rec) -> Signals:
    t = np.asarray(rec.columns["time"], float)
    return Signals(rec.name, {k: (t, np.asarray(v, float)) for k, v in rec.columns.items()
                              if k != "time"})


def _key(name: str, params: dict) -> tuple:
    sel = next(((k, params[k]) for k in ("motor", "axis", "output") if k in params), None)
    return (name, sel)


def _found(doc) -> dict:
    return {_key(e["name"], e["parameters"]): e["parameters"] for e in doc["effects"]}


def _param_ok(name: str, truth: dict, got: dict) -> tuple[bool, float | None]:
    """Parameters within the contract's tolerance; returns (ok, worst error in % or ms)."""
    nums = {k: float(v) for k, v in truth.items() if k not in ("motor", "axis", "output")}
    if name == "deadzone":
        # the truth's width is the total dead band (kernel.c zeroes |u| <= width/2); the
        # diagnosis' width is the half band (zero for |u| < width): compare the same band
        nums["width"] *= 0.5
    if name == "input_delay":
        err = abs(float(got["delay_s"]) - nums["delay_s"]) * 1e3
        return err <= 5.0, err
    if len(nums) == 1:
        (k, v), = nums.items()
        err = 100 * abs(float(got[k]) - v) / abs(v)
        return err <= 10.0, err
    mag = max(abs(v) for v in nums.values())
    dom = max(nums, key=lambda k: abs(nums[k]))
    worst = 0.0
    ok = True
    for k, v in nums.items():
        tol = 0.1 * (abs(v) if k == dom else mag)
        e = abs(float(got.get(k, 0.0)) - v)
        ok &= e <= tol + 1e-15
        worst = max(worst, 100 * e / mag)
    return ok, worst


def score(spec, expect, doc) -> dict:
    """Right / confident-wrong / parameter errors of one record (the contract's rules)."""
    v = doc["verdict"]
    found = _found(doc)
    truth = {_key(n, p): (n, p) for n, p in effect_items(expect.effects)}
    res = {"verdict": v, "found": sorted(f"{k[0]}{'' if k[1] is None else k[1]}" for k in found),
           "right": False, "params_ok": None, "errors": {}, "wrong_claim": False}
    if expect.kind == "clean":
        res["right"] = v == "no_missing_physics"
        res["wrong_claim"] = v in ("mismatch", "indistinguishable")
    elif expect.kind in ("set", "tie"):
        same = set(found) == set(truth)
        if expect.kind == "set":
            res["right"] = v == "mismatch" and same
        else:
            alts = [set(_key(n, p) for n, p in effect_items(a)) for a in expect.alternatives]
            tied = [set(_found({"effects": a["effects"]})) for a in doc["alternatives"]]
            res["right"] = (v == "mismatch" and same) or (
                v == "indistinguishable" and (same or set(truth) in tied)
                and all(t == set(truth) or t in alts for t in [set(found)] + tied))
        if same:
            oks = []
            for k, (n, p) in truth.items():
                ok, err = _param_ok(n, p, found[k])
                oks.append(ok)
                res["errors"][f"{n}{'' if k[1] is None else k[1]}"] = round(err, 2)
            res["params_ok"] = all(oks)
    elif expect.kind == "ooc":
        ok = set()
        for a in expect.alternatives:
            ok |= {_key(n, p) for n, p in effect_items(a)}
        named = set(found) | {k for a in doc["alternatives"] for k in _found({"effects": a["effects"]})}
        if v == "unexplained":
            res["right"] = True
        elif v in ("mismatch", "indistinguishable"):
            res["right"] = bool(named) and named <= ok
            res["wrong_claim"] = not res["right"]
    return res


def diagnose_one(spec, expect) -> dict:
    """Simulate, diagnose and score one record (a top-level function: worker processes run it)."""
    rec = simulate(spec)
    card = card_from_meta(rec.meta, rec.columns)
    t0 = time.perf_counter()
    doc = diagnose(card, signals_of(rec)).to_json()
    s = score(spec, expect, doc)
    labels = {e["evidence"].get("label", e["name"]) for e in doc["effects"]}
    rel = next((c["relevance"] for c in doc["candidates"] if set(c["effects"]) == labels), {})
    # what the selection saw of each reported effect (to calibrate its rules on the twins)
    s["evidence"] = {e["evidence"].get("label", e["name"]): {"delta_bic": e.get("delta_bic"),
                                              "relevance": rel.get(e["evidence"].get("label")),
                                              "heldout": e["evidence"].get("heldout_gain_chi2")}
                     for e in doc["effects"]}
    for e in doc["effects"]:
        if "trend" in e["evidence"]:
            s["evidence"][e["evidence"]["label"]]["segments"] = e["evidence"]["trend"]["segments"]
    s["consistency"] = doc.get("consistency")
    rs = doc.get("residual_structure") or {}
    s["structure"] = {k: rs.get(k) for k in ("z", "share", "amplitude", "output", "signal",
                                             "correlation", "story_incomplete")}
    # the loudest significant structure (what the story rule measures), to calibrate it
    loudest = incomplete_story(rs, threshold=0.0)
    s["structure"]["loudest"] = loudest["amplitude"] if loudest else 0.0
    s.update(name=spec.name, category=spec.category, kind=expect.kind, note=expect.note,
             cpu_s=doc["cpu_s"], wall_s=time.perf_counter() - t0,
             duration_s=spec.duration_s, rate_hz=spec.log_rate_hz)
    return s


def run(items, *, verbose=False, only=None, out=None, jobs: int = 1) -> list[dict]:
    """Diagnose and score every (spec, expect); one dict per record, in the set's order.

    ``jobs`` > 1 spreads the records over that many processes; each record's ``cpu_s`` is the
    diagnosis' own process time, so the figures do not depend on it."""
    items = [(spec, expect) for spec, expect in items if not only or spec.category == only]
    if jobs > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"))
        results = pool.map(diagnose_one, [i[0] for i in items], [i[1] for i in items])
    else:
        pool = None
        results = (diagnose_one(spec, expect) for spec, expect in items)
    rows = []
    try:
        for s in results:
            rows.append(s)
            if verbose:
                print(f"{s['name']:<13} {s['category']:<11} {s['note'][:44]:<44} -> {s['verdict']:<18} "
                      f"{', '.join(s['found'])[:70]:<70} {'OK' if s['right'] else 'MISS'}"
                      f"{'' if s['params_ok'] in (None, True) else ' (params off)'} {s['errors']} "
                      f"cpu {s['cpu_s']:.1f}", flush=True)
            if out:
                Path(out).write_text(json.dumps(rows, indent=1, default=str))
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return rows


def table(rows: list[dict]) -> str:
    """Per category: right, confident wrong claims, parameters within tolerance, CPU."""
    cats = ("clean", "vehicle", "axis", "two_effects", "tie", "ooc", "stand")
    lines = [f"{'category':<12} {'n':>3} {'right':>8} {'wrong claims':>12} {'params ok':>10} "
             f"{'cpu s mean/max':>15}"]
    for cat in cats:
        rs = [r for r in rows if r["category"] == cat]
        if not rs:
            continue
        n = len(rs)
        right = sum(r["right"] for r in rs)
        wrong = sum(r["wrong_claim"] for r in rs)
        pk = [r["params_ok"] for r in rs if r["params_ok"] is not None]
        cpu = [r["cpu_s"] for r in rs]
        lines.append(f"{cat:<12} {n:>3} {right:>4}/{n:<3} {wrong:>12} "
                     f"{(f'{sum(pk)}/{len(pk)}' if pk else '-'):>10} "
                     f"{np.mean(cpu):>7.1f}/{max(cpu):<7.1f}")
    incat = [r for r in rows if r["kind"] in ("set", "tie")]
    if incat:
        lines.append(f"in-catalogue right effect set {sum(r['right'] for r in incat)}/{len(incat)} "
                     f"({100 * np.mean([r['right'] for r in incat]):.1f} %); clean false alarms "
                     f"{sum(not r['right'] for r in rows if r['kind'] == 'clean')}/"
                     f"{sum(r['kind'] == 'clean' for r in rows)}; out-of-catalogue confident wrong "
                     f"claims {sum(r['wrong_claim'] for r in rows if r['kind'] == 'ooc')}/"
                     f"{sum(r['kind'] == 'ooc' for r in rows)}")
    sixty = [r["cpu_s"] for r in rows if r["duration_s"] == 60 and r["rate_hz"] == 200
             and r["category"] != "stand"]
    if sixty:
        lines.append(f"60 s / 200 Hz flights: CPU {np.median(sixty):.1f} s median, "
                     f"{max(sixty):.1f} s max (target <= 30 s on one core)")
    return "\n".join(lines)
