"""Monte Carlo throughput: ``python benchmarks/sweep.py [CASE] [--samples 200] [--workers 2]``.

Runs ``bench sweep``'s library call (:func:`bench.cases.sweep.sweep`) on roll_lqg with the default
dispersions (uniform ±20 % on inertia, b_T and ω_m; delay uniform on the tick grid in 40–80 ms) and
prints (never asserts) the throughput: samples per second of wall time, wall ms per sample, and the
per-sample cost relative to one unrecorded nominal run of the same case in this process (which
shows what building each sample -- FMU instantiation, controller synthesis -- and the worker pool
add to the simulation itself).  The pass probability and its Wilson 95 % interval are printed too,
so a throughput gained by breaking the runs would show.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def nominal_run_s(case_file) -> float:
    """Wall time [s] of one unrecorded run of the case, build included (what a sample does)."""
    from bench.cases.runner import run_case
    from bench.cases.schema import load_case

    case = load_case(case_file)
    t0 = time.perf_counter()
    run_case(case_file, case=case, record=False, write_json=False)
    return time.perf_counter() - t0


def measure(case_file=ROOT / "testcases" / "roll_lqg.yaml", samples: int = 200, workers: int = 2,
            seed: int = 0) -> dict:
    from bench.cases.sweep import sweep

    single = min(nominal_run_s(case_file) for _ in range(2))
    res = sweep(case_file, samples=samples, seed=seed, workers=workers)
    per = res.wall_s / samples
    return {"case": res.case, "samples": samples, "workers": workers, "wall_s": res.wall_s,
            "samples_per_s": samples / res.wall_s, "ms_per_sample": per * 1e3,
            "single_run_s": single, "per_sample_vs_single": per / single,
            "pass_probability": res.probability, "interval": list(res.interval)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", default=str(ROOT / "testcases" / "roll_lqg.yaml"))
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    r = measure(a.case, a.samples, a.workers, a.seed)
    if a.json:
        print(json.dumps(r))
        return 0
    lo, hi = r["interval"]
    print(f"{r['case']}: {r['samples']} samples on {r['workers']} workers in {r['wall_s']:.1f} s")
    print(f"  throughput           : {r['samples_per_s']:.2f} samples/s ({r['ms_per_sample']:.0f} ms each)")
    print(f"  one nominal run      : {r['single_run_s'] * 1e3:.0f} ms (build + run, unrecorded)")
    print(f"  per sample / single  : {r['per_sample_vs_single']:.2f} (2 workers: ideal 0.5)")
    print(f"  pass probability     : {r['pass_probability']:.3f} (Wilson 95 % [{lo:.3f}, {hi:.3f}])")
    return 0


if __name__ == "__main__":
    sys.exit(main())
