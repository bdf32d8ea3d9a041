"""Write truth records to a folder, with their expected answers, and the time each took.

    .venv/bin/python -m benchmarks.vehicletruth --dev 1 --out twins1/            # all twins of k = 1
    .venv/bin/python -m benchmarks.vehicletruth --dev 2 --only ooc --out t2/      # one category
    .venv/bin/python -m benchmarks.vehicletruth --concealed --out set/            # the frozen set

Each record is ``<name>.csv`` + ``<name>.json`` (the sidecar: what the user knows); ``expect.json``
lists per record its category, the expected kind, effects and alternatives, and the readable
label.  One line per record on stdout: name, category, duration, log rate, simulation time.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from . import CONCEALED, dev_twins, simulate, write_record


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.vehicletruth",
                                 description=__doc__.splitlines()[0])
    which = ap.add_mutually_exclusive_group(required=True)
    which.add_argument("--dev", type=int, metavar="K", help="development twins K >= 1 (seeds + K*100000)")
    which.add_argument("--concealed", action="store_true", help="the frozen concealed set itself")
    ap.add_argument("--only", metavar="CATEGORY", help="one category (clean, vehicle, axis, ...)")
    ap.add_argument("--out", required=True, type=Path, help="folder to write into (created)")
    args = ap.parse_args(argv)
    if args.dev is not None and args.dev < 1:
        print(f"--dev: expected K >= 1, got {args.dev}", file=sys.stderr)
        return 2
    items = CONCEALED if args.concealed else dev_twins(args.dev)
    if args.only:
        items = tuple((s, e) for s, e in items if s.category == args.only)
        if not items:
            cats = sorted({s.category for s, _ in CONCEALED})
            print(f"--only: no category {args.only!r}; expected one of {', '.join(cats)}", file=sys.stderr)
            return 2
    expect = {}
    total = 0.0
    for spec, exp in items:
        t0 = time.process_time()
        rec = simulate(spec)
        cpu = time.process_time() - t0
        total += cpu
        write_record(rec, args.out)
        expect[spec.name] = {"category": spec.category, "kind": exp.kind, "effects": exp.effects,
                             "alternatives": list(exp.alternatives), "note": exp.note}
        print(f"{spec.name:14s} {spec.category:12s} {spec.duration_s:5.0f} s {spec.log_rate_hz:4.0f} Hz "
              f"cpu {cpu:5.2f} s  ({cpu / spec.duration_s * 60:4.2f} s per 60 s)")
    (args.out / "expect.json").write_text(json.dumps(expect, indent=1, sort_keys=True) + "\n")
    print(f"{len(items)} records, cpu {total:.1f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
