"""Scale-out of the regression: ``python benchmarks/regress.py [DIR] [--quick]``.

Runs the whole suite (default ``testcases/``, unrecorded) three ways in this process and prints
wall times and ratios:

* serial (one process);
* ``--workers 2`` local processes — speed-up = serial / 2 workers (target >= 1.6x);
* a Dask scheduler with two single-threaded worker processes on 127.0.0.1 — overhead =
  Dask / local 2 workers - 1 (target <= 15 %), cluster start-up excluded.

``--quick`` runs only the first four cases.  Never asserts.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def measure(target=ROOT / "testcases", quick: bool = False) -> dict:
    from distributed import Client, LocalCluster

    from bench.cases.regression import find_cases, run_suite

    paths = find_cases(target)
    if quick:
        paths = paths[:4]
    t_serial, r1 = _timed(lambda: run_suite(paths, workers=1, record=False))
    t_local, r2 = _timed(lambda: run_suite(paths, workers=2, record=False))
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None)
    try:
        # warm the workers (imports) so start-up is excluded, as for the local pool's first task
        with Client(cluster.scheduler_address) as c:
            c.run(lambda: __import__("bench.cases.runner"))
        t_dask, r3 = _timed(lambda: run_suite(paths, scheduler=cluster.scheduler_address, record=False))
    finally:
        cluster.close()
    differ = [a.case for a, b, c in zip(r1, r2, r3) if not a.metrics == b.metrics == c.metrics]
    return {"cases": len(paths), "serial_s": t_serial, "workers2_s": t_local, "dask2_s": t_dask,
            "speedup_workers2": t_serial / t_local, "dask_overhead": t_dask / t_local - 1,
            "identical_metrics": not differ, "differing_cases": differ,
            "errors": sorted({f"{r.case}: {r.error}" for r in (*r1, *r2, *r3) if r.error})}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("target", nargs="?", default=str(ROOT / "testcases"))
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    r = measure(a.target, a.quick)
    if a.json:
        print(json.dumps(r))
        return
    print(f"{r['cases']} cases: serial {r['serial_s']:.1f} s, 2 local workers {r['workers2_s']:.1f} s, "
          f"Dask 2 workers {r['dask2_s']:.1f} s")
    print(f"  speed-up with 2 workers : {r['speedup_workers2']:.2f} x  (target >= 1.6)")
    print(f"  Dask overhead over local: {100 * r['dask_overhead']:+.1f} %  (target <= 15 %)")
    print(f"  identical metrics in all three: {r['identical_metrics']}"
          + (f" (differ: {', '.join(r['differing_cases'])})" if r["differing_cases"] else ""))
    for e in r["errors"]:
        print(f"  error: {e}")


if __name__ == "__main__":
    main()
