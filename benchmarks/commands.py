"""Whole commands timed as processes, beside the peer's equivalent: ``python benchmarks/commands.py``.

What a user times is the command, start-up included.  :func:`time_processes` runs each command
and its reference as separate processes -- a warm-up of each first, then ``runs`` rounds that
alternate command and reference so both see the same machine load -- and reports the median and
min–max wall time of each, the ratio of the medians (and of the minima), and the load average
before and after.  Never asserts: the figures are printed and returned.

Entries here (issue 18 item 2, ``bench fmu run`` with every output to CSV against FMPy):

- the quadrotor FMU, 100 s at 1 ms (100 001 rows x 24 outputs);
- the Reference FMUs' VanDerPol, FMI 2 and FMI 3, 100 s at 1 ms, when ``BENCH_REFERENCE_FMUS``
  names a Reference-FMUs tree built into ``build2``/``build3`` (see ``reference_fmus.py``).

Each against two references: FMPy's own command line (``fmpy simulate ... --output-file``:
``simulate_fmu`` then ``fmpy.util.write_csv``), and the strictest FMPy a user could write --
``simulate_fmu`` with the same step and outputs, then ``numpy.savetxt('%.17g')``.  Target: bench
<= 0.5 x FMPy.  Other engineers add their commands as further :class:`Entry` lists.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
BIN = Path(PY).parent


@dataclass
class Entry:
    """One command and the peers' equivalents, each a whole process.

    Attributes
    ----------
    name : str
        What is compared.
    command : list of str
        argv of the command.
    references : dict
        Reference name (``"fmpy simulate (CLI)"``) -> argv; one table row each.
    target : float, optional
        The command's time over each reference's must be at most this.
    cwd : path, optional
        Working directory of all (default the repository).
    env : dict
        Extra environment variables of all.
    """

    name: str
    command: list[str]
    references: dict[str, list[str]]
    target: float | None = None
    cwd: Path | None = None
    env: dict = field(default_factory=dict)


def _run(argv, cwd, env) -> tuple[float, float]:
    """(wall, CPU) seconds of one process (CPU: user + system of the child and its children)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=cwd, env={**os.environ, **env}, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"{' '.join(map(str, argv[:4]))} ...: exit {proc.returncode}: {tail}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _load() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def time_processes(entries: list[Entry], *, runs: int = 5, warmup: int = 1,
                   stream=sys.stdout) -> list[dict]:
    """Time every entry's command and references as whole processes.

    Parameters
    ----------
    runs : int
        Timed rounds after the warm-up (each round: the command, then each reference).
    warmup : int
        Untimed rounds first (file caches, compiled helpers, built FMUs).

    Returns
    -------
    list of dict
        One per (entry, reference): ``name``, ``reference_name``, ``command`` and ``reference``
        (``median_s``, ``min_s``, ``max_s``, ``runs_s``), ``ratio_median``, ``ratio_min``,
        ``target``, ``ok``, ``load_before``, ``load_after``; or ``error`` when a process failed.
    """
    out = []
    for e in entries:
        cwd = e.cwd or ROOT
        load = _load()
        argvs = {"": e.command, **e.references}
        try:
            for _ in range(warmup):
                for argv in argvs.values():
                    _run(argv, cwd, e.env)
            walls = {key: [] for key in argvs}
            cpus = {key: [] for key in argvs}
            for _ in range(runs):
                for key, argv in argvs.items():
                    wall, cpu = _run(argv, cwd, e.env)
                    walls[key].append(wall)
                    cpus[key].append(cpu)
        except RuntimeError as exc:
            out.append({"name": e.name, "reference_name": "-", "error": str(exc)})
            continue
        stats = {key: {"median_s": statistics.median(ts), "min_s": min(ts), "max_s": max(ts),
                       "runs_s": ts, "cpu_median_s": statistics.median(cpus[key])}
                 for key, ts in walls.items()}
        for ref in e.references:
            ratio = stats[""]["median_s"] / stats[ref]["median_s"]
            out.append({"name": e.name, "reference_name": ref, "target": e.target,
                        "command": stats[""], "reference": stats[ref], "ratio_median": ratio,
                        "ratio_min": stats[""]["min_s"] / stats[ref]["min_s"],
                        "ratio_cpu": stats[""]["cpu_median_s"] / stats[ref]["cpu_median_s"],
                        "ok": None if e.target is None else ratio <= e.target,
                        "load_before": load, "load_after": _load()})
    print_table(out, runs, stream)
    return out


def print_table(results: list[dict], runs: int, stream=sys.stdout) -> None:
    print(f"whole processes, {runs} runs after a warm-up; wall median [min-max] s; ratio of the "
          f"medians (of the minima, of the median CPU times); {os.cpu_count()} CPUs", file=stream)
    w = max([len(r["name"]) for r in results] + [10])
    print(f"{'command':<{w}}  {'command [s]':>22}  {'reference [s]':>22}  {'ratio':>6}  {'(min)':>6}  "
          f"{'(CPU)':>6}  {'target':>6}  load  reference", file=stream)
    for r in results:
        if "error" in r:
            print(f"{r['name']:<{w}}  error: {r['error']}", file=stream)
            continue
        c, f = r["command"], r["reference"]
        cell = lambda d: f"{d['median_s']:.2f} [{d['min_s']:.2f}-{d['max_s']:.2f}]"  # noqa: E731
        verdict = "" if r["ok"] is None else ("ok" if r["ok"] else "MISS")
        print(f"{r['name']:<{w}}  {cell(c):>22}  {cell(f):>22}  {r['ratio_median']:6.3f}  "
              f"{r['ratio_min']:6.3f}  {r['ratio_cpu']:6.3f}  "
              f"{'<= %g' % r['target'] if r['target'] else '':>6}  "
              f"{r['load_before']}->{r['load_after']}  {r['reference_name']} {verdict}", file=stream)


# -- the bench fmu run entries ----------------------------------------------------------------
FMPY_SAVETXT = """
import sys
import numpy as np
from fmpy import read_model_description, simulate_fmu
path, h, stop, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
md = read_model_description(path)
names = [v.name for v in md.modelVariables if v.causality == "output" and not v.shape
         and getattr(v, "alias", None) is None]
r = simulate_fmu(path, step_size=h, stop_time=stop, output_interval=h, output=names)
with open(out, "w") as f:
    f.write(",".join(["time", *names]) + "\\n")
    np.savetxt(f, np.column_stack([r[n] for n in ["time", *names]]), delimiter=",", fmt="%.17g")
"""


def fmu_run_entries(out_dir: Path, *, stop: float = 100.0, step: float = 1e-3,
                    reference_fmus: str | None = None) -> list[Entry]:
    """``bench fmu run`` (every output to CSV) vs FMPy on the quadrotor FMU and VanDerPol."""
    from bench.blocks.fmu_build import ensure_fmu

    fmus = [("quadrotor", ensure_fmu(ROOT / "fmus" / "quadrotor.fmu"))]
    ref = reference_fmus or os.environ.get("BENCH_REFERENCE_FMUS")
    if ref:
        fmus += [(f"VanDerPol FMI {v}", Path(ref) / f"build{v}" / "fmus" / "VanDerPol.fmu") for v in (2, 3)]
    entries = []
    for label, fmu in fmus:
        csv = str(out_dir / f"{label.replace(' ', '_')}.csv")
        bench = [str(BIN / "bench"), "fmu", "run", str(fmu), "--step-size", repr(step),
                 "--stop-time", repr(stop), "-o", csv]
        cli = [str(BIN / "fmpy"), "simulate", str(fmu), "--step-size", repr(step), "--stop-time",
               repr(stop), "--output-interval", repr(step), "--output-file", csv + ".fmpy"]
        script = [PY, "-c", FMPY_SAVETXT, str(fmu), repr(step), repr(stop), csv + ".savetxt"]
        entries.append(Entry(f"bench fmu run {label}", bench,
                             {"fmpy simulate (CLI)": cli, "simulate_fmu + np.savetxt": script}, 0.5))
    return entries


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="timed runs after the warm-up (>= 5)")
    ap.add_argument("--stop-time", type=float, default=100.0)
    ap.add_argument("--reference-fmus", default=None,
                    help="Reference-FMUs tree with build2/build3 (default $BENCH_REFERENCE_FMUS)")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-commands-") as tmp:
        time_processes(fmu_run_entries(Path(tmp), stop=a.stop_time, reference_fmus=a.reference_fmus),
                       runs=a.runs)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
