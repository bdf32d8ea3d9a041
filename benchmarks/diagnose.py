"""Diagnosis on the concealed truth-simulator set: per-category accuracy and run time.

    .venv/bin/python benchmarks/diagnose.py            # all 41 records (~3-6 min on one core)
    .venv/bin/python benchmarks/diagnose.py -v         # plus one line per record
    .venv/bin/python benchmarks/diagnose.py --only clean
    .venv/bin/python benchmarks/diagnose.py --vehicle [--dev K] [-v] [--out rows.json] [--jobs 2]

Prints, per category: right effect set, false alarms, parameter errors (delay in ms, others in
% of the truth), how many true parameters lie inside the reported 95 % profile interval,
held-out NRMSE before/after, run time (wall and CPU).  Never asserts: the
figures are what they are (targets: right set >= 95 %, no false alarm on clean, delay +-5 ms,
others within 10 %, a 40 s / 200 Hz record with the full catalogue <= 10 s on one core).
The set (benchmarks/truthsim/concealed.py) was frozen before any tuning on it.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run as a script from anywhere

from bench.diagnose.core import diagnose  # noqa: E402
from bench.plants.cards import ModelCard  # noqa: E402
from benchmarks.truthsim import simulate_signals  # noqa: E402
from benchmarks.truthsim.concealed import SET, Concealed  # noqa: E402

CARD = ModelCard(kind="transfer_function", name="roll_axis", input="u", output="roll",
                 num=[2687.0], den=[1.0, 15.36, 0.0, 0.0])


def score(item, doc) -> dict:
    truth = dict(item.spec.effects)
    found = {e["name"]: next(iter(e["parameters"].values())) for e in doc["effects"]}
    alts = {x["name"] for a in doc["alternatives"] for x in a["effects"]}
    v = doc["verdict"]
    if item.expect == "clean":
        right = v == "no_missing_physics"
    elif item.expect == "tie":
        right = v == "indistinguishable" and set(truth) <= set(found) | alts
    else:
        right = v == "mismatch" and set(found) == set(truth)
    false = [n for n in found if n not in truth] if item.expect != "tie" else []
    errs = {}
    covered = []  # truth inside the reported 95 % profile interval, per found true parameter
    ci = {e["name"]: e["evidence"].get("ci95") for e in doc["effects"]}
    for n, val in truth.items():
        if n in found and found[n] is not None:
            errs[n] = (abs(found[n] - val) * 1e3 if n == "input_delay"
                       else 100 * abs(found[n] - val) / abs(val))
            if ci.get(n):
                covered.append(ci[n][0] <= val <= ci[n][1])
    return {"right": right, "false": false, "errs": errs, "found": found, "alts": sorted(alts),
            "covered": covered}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-v", "--verbose", action="store_true")
    ap.add_argument("--only", help="one category")
    ap.add_argument("--dev", type=int, nargs="?", const=1, default=0, metavar="K",
                    help="development twin K (default 1): same specs, seeds + K * 100000 "
                         "(tune on these, never on the set)")
    ap.add_argument("--vehicle", action="store_true",
                    help="the whole-vehicle part: the vehicle truth's records (issue 15)")
    ap.add_argument("--out", help="--vehicle: write the per-record results (JSON) here")
    ap.add_argument("--jobs", type=int, default=1,
                    help="--vehicle: records diagnosed in parallel processes (CPU figures are "
                         "per process)")
    args = ap.parse_args(argv)
    if args.vehicle:
        from benchmarks.diagnose_vehicle import run, table
        from benchmarks.vehicletruth import CONCEALED, dev_twins

        items = dev_twins(args.dev) if args.dev else CONCEALED
        rows = run(items, verbose=args.verbose, only=args.only, out=args.out, jobs=args.jobs)
        print(table(rows))
        return 0
    rows = defaultdict(list)
    items = SET
    if args.dev:
        items = tuple(Concealed(replace(c.spec, seed=c.spec.seed + 100000 * args.dev,
                                        name=f"dev{args.dev}_" + c.spec.name),
                                c.expect) for c in SET)
    for item in items:
        if args.only and item.spec.category != args.only:
            continue
        sig = simulate_signals(item.spec)
        t0 = time.perf_counter()
        d = diagnose(CARD, sig)
        doc = d.to_json()
        s = score(item, doc)
        s.update(doc=doc, item=item, wall=time.perf_counter() - t0)
        rows[item.spec.category].append(s)
        if args.verbose:
            print(f"{item.spec.name:<16} truth {item.spec.effects} -> {doc['verdict']} "
                  f"{ {k: round(v, 4) for k, v in s['found'].items()} } alts {s['alts']} "
                  f"{'OK' if s['right'] else 'MISS'} err {({k: round(v, 1) for k, v in s['errs'].items()})} "
                  f"ci {({e['name']: e['evidence']['ci95'] for e in doc['effects']})} "
                  f"nrmse {doc['nrmse_before']:.3f}->{doc['nrmse_after']:.3f} cpu {doc['cpu_s']:.2f}s",
                  file=sys.stderr, flush=True)
    print(f"{'category':<12} {'n':>3} {'right':>7} {'false':>6} {'delay err ms':>14} "
          f"{'other err %':>13} {'in 95% CI':>9} {'NRMSE before':>13} {'after':>7} {'cpu s mean/max':>15} "
          f"{'wall s max':>10}")
    tot_n = tot_r = 0
    for cat in ("closed_loop", "heavy_noise", "burst", "two_effects", "mimic", "clean"):
        rs = rows.get(cat)
        if not rs:
            continue
        n = len(rs)
        right = sum(r["right"] for r in rs)
        tot_n += n
        tot_r += right
        false = sum(len(r["false"]) for r in rs) if cat != "clean" else sum(not r["right"] for r in rs)
        de = [v for r in rs for k, v in r["errs"].items() if k == "input_delay"]
        oe = [v for r in rs for k, v in r["errs"].items() if k != "input_delay"]
        nb = statistics.mean(r["doc"]["nrmse_before"] for r in rs)
        na = statistics.mean(r["doc"]["nrmse_after"] for r in rs)
        cpu = [r["doc"]["cpu_s"] for r in rs]
        wall = [r["wall"] for r in rs]
        fmt = lambda xs: f"{max(xs):.1f} max" if xs else "-"  # noqa: E731
        cov = [c for r in rs for c in r["covered"]]
        cov_s = f"{sum(cov)}/{len(cov)}" if cov else "-"
        print(f"{cat:<12} {n:>3} {right:>3}/{n:<3} {false:>6} {fmt(de):>14} {fmt(oe):>13} {cov_s:>9} "
              f"{nb:>13.4f} {na:>7.4f} {statistics.mean(cpu):>7.2f}/{max(cpu):<7.2f} {max(wall):>10.2f}")
    if tot_n:
        cov = [c for rs in rows.values() for r in rs for c in r["covered"]]
        print(f"{'all':<12} {tot_n:>3} {tot_r:>3}/{tot_n:<3} ({100 * tot_r / tot_n:.1f} % right effect set; "
              f"{sum(cov)}/{len(cov)} true parameters inside the 95 % interval)")
    forty = [r["doc"]["cpu_s"] for rs in rows.values() for r in rs
             if abs(r["doc"]["record"]["duration_s"] - 40.0) < 1e-6]
    if forty:
        print(f"40 s / 200 Hz records, full catalogue: CPU {statistics.median(forty):.2f} s median, "
              f"{max(forty):.2f} s max (target <= 10 s on one core)")
    if not args.only:
        card_kinds()
    return 0


def card_kinds() -> None:
    """Cost per card kind on one 40 s / 200 Hz record (seed 4400, not in the set)."""
    from pathlib import Path

    from benchmarks.truthsim import TruthSpec

    root = Path(__file__).resolve().parents[1]
    spec = TruthSpec("kinds", "perf", 4400, {"input_delay": 0.06, "actuator_lag": 15.0})
    sig = simulate_signals(spec)
    cards = {
        "transfer_function": CARD,
        "state_space": ModelCard(kind="state_space", input="u", output="roll",
                                 A=[[0, 1, 0], [0, 0, 1], [0, 0, -15.36]], B=[[0], [0], [2687.0]],
                                 C=[[1, 0, 0]]),
        "python linear_axis": ModelCard(kind="python", plant="linear_axis", parameters={"axis": "roll"},
                                        input="tau_x_cmd", output="phi"),
        "python quadrotor": ModelCard(kind="python", plant="quadrotor", input="tau_x_cmd", output="phi"),
        "fmu quadrotor": ModelCard(kind="fmu", fmu=str(root / "fmus" / "quadrotor.fmu"),
                                   input="tau_x_cmd", output="phi"),
    }
    print("card kind            verdict     effects                                   cpu s  wall s  "
          "linearize s")
    for label, card in cards.items():
        t0 = time.perf_counter()
        try:
            d = diagnose(card, sig, input_name="u", output_names=["roll"])
        except Exception as exc:  # an FMU that cannot be built here: say so, keep going
            print(f"{label:<20} unavailable: {exc}")
            continue
        doc = d.to_json()
        eff = ", ".join(f"{e['name']}={next(iter(e['parameters'].values())):.4g}" for e in doc["effects"])
        lin = doc["model"].get("linearize_s")
        print(f"{label:<20} {doc['verdict']:<11} {eff:<41} {doc['cpu_s']:>5.2f}  "
              f"{time.perf_counter() - t0:>6.2f}  {'' if lin is None else f'{lin:.3f}'}")


if __name__ == "__main__":
    sys.exit(main())
