"""Conformance against the Modelica Reference FMUs: ``python benchmarks/reference_fmus.py DIR``.

DIR is a Reference-FMUs source tree (v0.0.41 or newer, ``github:modelica/Reference-FMUs``) built
with cmake for both versions, by default into ``DIR/build2`` and ``DIR/build3``::

    cmake -S DIR -B DIR/build2 -DFMI_VERSION=2 -DCMAKE_BUILD_TYPE=Release && cmake --build DIR/build2
    cmake -S DIR -B DIR/build3 -DFMI_VERSION=3 -DCMAKE_BUILD_TYPE=Release && cmake --build DIR/build3

(GCC 12: remove ``-Werror`` from CMakeLists.txt for the Resource model under FMI 3.)  Each model
is run through the real CLI, ``bench fmu run FMU -o out.csv``, at its default experiment (the
step of the reference CSV where the model declares none, as for Feedthrough), and compared with
``DIR/<Model>/<Model>_out.csv``: same rows, same columns (for FMI 2, the columns its model has),
every value equal to relative 1e-6 (text cells exactly).  Prints a 10-row table; exit 1 if any
row fails.  CI cannot fetch the Reference FMUs, so this runs locally and is quoted in notes.
"""

from __future__ import annotations

import argparse
import csv
import math
import subprocess
import sys
import tempfile
from pathlib import Path

MODELS = ("BouncingBall", "Dahlquist", "Feedthrough", "Stair", "VanDerPol")
REL_TOL = 1e-6


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def cells_equal(a: str, b: str) -> bool:
    try:
        x, y = float(a), float(b)
    except ValueError:
        return a == b
    if math.isnan(x) or math.isnan(y):
        return math.isnan(x) and math.isnan(y)
    return math.isclose(x, y, rel_tol=REL_TOL, abs_tol=0.0)


def compare(ours: Path, ref: Path, fmi_version: int) -> str:
    """'pass' or the first difference."""
    h1, r1 = read_csv(ours)
    h2, r2 = read_csv(ref)
    if fmi_version == 3 and h1 != h2:
        return f"columns differ: {h1} vs {h2}"
    missing = [c for c in h1 if c not in h2]
    if missing or h1[0] != "time":
        return f"columns not in the reference: {missing or h1[:1]}"
    if len(r1) != len(r2):
        last = r1[-1][0] if r1 else "-"
        return f"{len(r1)} rows, reference has {len(r2)} (last time {last} vs {r2[-1][0]})"
    cols = [h2.index(c) for c in h1]
    for i, (a, b) in enumerate(zip(r1, r2)):
        for j, c in zip(range(len(h1)), cols):
            if not cells_equal(a[j], b[c]):
                return f"row {i + 2} ({h1[0]}={a[0]}), {h1[j]}: {a[j]} vs {b[c]}"
    return "pass"


def step_of(ref_rows: list[list[str]]) -> float:
    return float(ref_rows[1][0]) - float(ref_rows[0][0])


def has_default_step(fmu: Path) -> bool:
    from fmpy import read_model_description

    de = read_model_description(str(fmu), validate=False).defaultExperiment
    return de is not None and de.stepSize is not None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir", type=Path, help="Reference-FMUs source tree")
    ap.add_argument("--build2", type=Path, default=None, help="FMI 2 build dir (default DIR/build2)")
    ap.add_argument("--build3", type=Path, default=None, help="FMI 3 build dir (default DIR/build3)")
    ap.add_argument("--bench", default=str(Path(sys.executable).with_name("bench")),
                    help="bench executable")
    args = ap.parse_args(argv)
    builds = {2: args.build2 or args.dir / "build2", 3: args.build3 or args.dir / "build3"}
    rows, failed = [], 0
    with tempfile.TemporaryDirectory() as tmp:
        for model in MODELS:
            ref = args.dir / model / f"{model}_out.csv"
            for v in (2, 3):
                fmu = builds[v] / "fmus" / f"{model}.fmu"
                if not fmu.is_file() or not ref.is_file():
                    rows.append((model, v, "-", "-", f"missing {fmu if not fmu.is_file() else ref}"))
                    failed += 1
                    continue
                out = Path(tmp) / f"{model}{v}.csv"
                cmd = [args.bench, "fmu", "run", str(fmu), "-o", str(out)]
                if not has_default_step(fmu):
                    cmd += ["--step-size", repr(step_of(read_csv(ref)[1]))]
                proc = subprocess.run(cmd, capture_output=True, text=True)
                if proc.returncode != 0:
                    verdict = f"exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}"
                else:
                    verdict = compare(out, ref, v)
                h, r = read_csv(out) if out.is_file() else ([], [])
                failed += verdict != "pass"
                rows.append((model, v, len(r), len(h), verdict))
    print(f"{'model':13s} {'FMI':3s} {'rows':>5s} {'cols':>4s}  "
          f"verdict (vs <Model>_out.csv, rel {REL_TOL:g})")
    for model, v, n, c, verdict in rows:
        print(f"{model:13s} {v:<3d} {n!s:>5s} {c!s:>4s}  {verdict}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
