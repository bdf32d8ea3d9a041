"""Whole commands timed as processes, beside their references: ``python benchmarks/commands.py``.

What a user times is the command, start-up included.  :func:`time_processes` runs each command
and its references as separate processes -- a warm-up of each first, then ``runs`` rounds that
alternate command and references so all see the same machine load -- and reports the median and
min–max wall time of each, the median CPU time (user + system of the process and its children),
the ratio of the medians (and of the minima, and of the CPU times), the load average before and
after, and the verdict against the entry's limit.  Never asserts: the figures are printed and
returned.

Entries (issue 18) and their limits (on the medians):

============================ ============================================ ===========================
command                      reference                                    limit
============================ ============================================ ===========================
``bench fmu run`` to CSV     FMPy's CLI; ``simulate_fmu`` + ``np.savetxt`` <= 0.5 x reference
``bench run roll_lqg``       the import floor (below)                     <= 2.0 x floor
``bench run`` other cases    the import floor                             <= 2.5 x floor + sim s / 30
``bench regress -w 2``       ``bench regress`` serial (itself <= 6 s)     <= serial / 1.6
``bench diagnose`` (1 s)     the import floor                             <= 1.5 x floor + compute s
``bench [CMD ...] --help``   --                                           <= 0.3 s
============================ ============================================ ===========================

``bench fmu run``: the quadrotor FMU, 100 s at 1 ms (100 001 rows x 24 outputs), and the
Reference FMUs' VanDerPol, FMI 2 and FMI 3, when ``BENCH_REFERENCE_FMUS`` names a Reference-FMUs
tree built into ``build2``/``build3`` (see ``reference_fmus.py``); FMPy's own command line
(``fmpy simulate ... --output-file``: ``simulate_fmu`` then ``fmpy.util.write_csv``) and the
strictest FMPy a user could write (``simulate_fmu`` with the same step and outputs, then
``numpy.savetxt('%.17g')``).

The import floor is ``python -c "import numpy, scipy.linalg, fmpy, mcap, yaml, pydantic"``: the
libraries every run needs, imported, and nothing done.  Cases run as shipped (recording on).  The
diagnosis's compute time is measured in this process (the same call, best of three, its imports
done).  Other engineers add their commands as further :class:`Entry` lists.

Decisions
---------
A speed-up needs cores: when ``--workers 2`` misses 1.6x, :func:`why_workers_missed` says how many
cores the two workers got (CPU seconds over wall seconds; 1.6x needs at least 1.6 plus their
start-up) and the load average.  The gains cache and ``BENCH_LOG_DIR`` are left as the user has
them: the warm-up round is a user's first run, the timed rounds are the runs after it.  So is
Python's bytecode cache (:func:`process_environment`): an installation has its modules compiled.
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
BENCH = str(BIN / "bench")
#: the libraries every run needs, imported, and nothing done
FLOOR = [PY, "-c", "import numpy, scipy.linalg, fmpy, mcap, yaml, pydantic"]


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
        Reference name (``"fmpy simulate (CLI)"``) -> argv; one table row each (none: one row,
        an absolute limit).
    target : float, optional
        The command's median over each reference's may be at most this (plus ``offset_s``).
    offset_s : float
        Seconds added to the limit [s] (a simulated time / 30, a compute time); without
        references, the limit itself.
    cwd : path, optional
        Working directory of all (default the repository).
    env : dict
        Extra environment variables of all.
    """

    name: str
    command: list[str]
    references: dict[str, list[str]] = field(default_factory=dict)
    target: float | None = None
    offset_s: float = 0.0
    cwd: Path | None = None
    env: dict = field(default_factory=dict)


def process_environment(pycache: Path, environ=None) -> dict:
    """The environment of the timed processes: ``environ`` (default ``os.environ``) with
    Python's bytecode cache on, in ``pycache`` when the caller's switches it off.

    pip compiles a wheel's modules when it installs them, and Python caches a module's bytecode
    at its first import; ``PYTHONDONTWRITEBYTECODE`` (set on this machine) makes every process
    compile each module whose cache is missing or stale again -- every bench module of a fresh
    checkout, ~0.05-0.1 s of a 1 s ``bench run``, a cost no installed bench pays.  Then the
    timed processes cache their bytecode under ``pycache`` (``PYTHONPYCACHEPREFIX``; the
    checkout is not written): the warm-up round compiles, as a user's first run does, and the
    timed rounds read it -- the references (the import floor, FMPy) alike.
    """
    env = dict(os.environ if environ is None else environ)
    if env.pop("PYTHONDONTWRITEBYTECODE", None) is not None:
        env["PYTHONPYCACHEPREFIX"] = str(pycache)
    return env


def adopt_orphans() -> bool:
    """Make this process the reaper of its orphaned descendants (Linux ``PR_SET_CHILD_SUBREAPER``);
    False where that is not available.

    ``RUSAGE_CHILDREN`` counts the processes this one has reaped, with what they reaped: a
    process that outlives the command it was started by -- ``multiprocessing``'s fork server of
    ``bench regress --workers``, which exits just after its parent, and the workers it forked
    -- was counted nowhere, and the workers' cores came out near 0.
    """
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _children() -> set[int]:
    """This process's children (Linux; empty elsewhere)."""
    out: set[int] = set()
    for f in Path("/proc/self/task").glob("*/children"):
        out |= {int(pid) for pid in f.read_text().split()}
    return out


def _reap_adopted(known: set[int], timeout_s: float = 10.0) -> None:
    """Reap the children this process adopted (not in ``known``) from the command just run, and
    those they leave in turn: they exit with it (each held its stderr, now at its end).  Bounded:
    an unrelated orphan adopted meanwhile (in a test session) is left after ``timeout_s`` [s]."""
    end = time.monotonic() + timeout_s
    while (adopted := _children() - known) and time.monotonic() < end:
        for pid in adopted:
            try:
                os.waitpid(pid, os.WNOHANG)
            except ChildProcessError:
                pass
        time.sleep(0.002)


def _run(argv, cwd, env) -> tuple[float, float]:
    """(wall, CPU) seconds of one process (CPU: user + system of the child and all its
    descendants, those that outlive it included: :func:`adopt_orphans`)."""
    known = _children()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    _reap_adopted(known)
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
        One per (entry, reference), or one per entry without references: ``name``,
        ``reference_name``, ``command`` and ``reference`` (``median_s``, ``min_s``, ``max_s``,
        ``runs_s``, ``cpu_median_s``), ``ratio_median``, ``ratio_min``, ``ratio_cpu``,
        ``target``, ``offset_s``, ``limit_s``, ``limit_text``, ``value`` (what the limit is on:
        (median - offset) / reference median, or the median in seconds), ``ok``,
        ``load_before``, ``load_after``; or ``error`` when a process failed.
    """
    adopt_orphans()
    with tempfile.TemporaryDirectory(prefix="bench-pycache-") as pycache:
        out = _time_entries(entries, runs, warmup, process_environment(Path(pycache)))
    print_table(out, runs, stream)
    return out


def _time_entries(entries: list[Entry], runs: int, warmup: int, environ: dict) -> list[dict]:
    out = []
    for e in entries:
        cwd = e.cwd or ROOT
        env = {**environ, **e.env}
        load = _load()
        argvs = {"": e.command, **e.references}
        print(f"  {e.name} ...", file=sys.stderr, flush=True)
        try:
            for _ in range(warmup):
                for argv in argvs.values():
                    _run(argv, cwd, env)
            walls = {key: [] for key in argvs}
            cpus = {key: [] for key in argvs}
            for _ in range(runs):
                for key, argv in argvs.items():
                    wall, cpu = _run(argv, cwd, env)
                    walls[key].append(wall)
                    cpus[key].append(cpu)
        except RuntimeError as exc:
            out.append({"name": e.name, "reference_name": "-", "error": str(exc)})
            continue
        stats = {key: {"median_s": statistics.median(ts), "min_s": min(ts), "max_s": max(ts),
                       "runs_s": ts, "cpu_median_s": statistics.median(cpus[key])}
                 for key, ts in walls.items()}
        cmd = stats[""]
        if not e.references:
            out.append({"name": e.name, "reference_name": "-", "command": cmd, "reference": None,
                        "target": None, "offset_s": e.offset_s, "limit_s": e.offset_s,
                        "limit_text": f"<= {e.offset_s:g} s", "value": cmd["median_s"],
                        "ok": cmd["median_s"] <= e.offset_s, "load_before": load,
                        "load_after": _load()})
        for ref in e.references:
            r = stats[ref]
            limit = None if e.target is None else e.target * r["median_s"] + e.offset_s
            text = "" if e.target is None else (f"<= {e.target:.3g}x" + (
                f" + {e.offset_s:.2f} s" if e.offset_s else ""))
            out.append({"name": e.name, "reference_name": ref, "target": e.target,
                        "command": cmd, "reference": r, "ratio_median": cmd["median_s"] / r["median_s"],
                        "ratio_min": cmd["min_s"] / r["min_s"],
                        "ratio_cpu": cmd["cpu_median_s"] / r["cpu_median_s"],
                        "offset_s": e.offset_s, "limit_s": limit, "limit_text": text,
                        "value": (cmd["median_s"] - e.offset_s) / r["median_s"],
                        "ok": None if limit is None else cmd["median_s"] <= limit,
                        "load_before": load, "load_after": _load()})
    return out


def print_table(results: list[dict], runs: int, stream=sys.stdout) -> None:
    print(f"whole processes, {runs} runs after a warm-up; wall median [min-max] s; ratio of the "
          f"medians (of the minima, of the median CPU times); {os.cpu_count()} CPUs", file=stream)
    w = max([len(r["name"]) for r in results] + [10])
    print(f"{'command':<{w}}  {'command [s]':>22}  {'reference [s]':>22}  {'ratio':>6}  {'(min)':>6}  "
          f"{'(CPU)':>6}  {'limit':>16}  load  reference", file=stream)
    cell = lambda d: f"{d['median_s']:.2f} [{d['min_s']:.2f}-{d['max_s']:.2f}]"  # noqa: E731
    for r in results:
        if "error" in r:
            print(f"{r['name']:<{w}}  error: {r['error']}", file=stream)
            continue
        verdict = "" if r["ok"] is None else ("ok" if r["ok"] else "MISS")
        if r["reference"] is None:
            print(f"{r['name']:<{w}}  {cell(r['command']):>22}  {'':>22}  {'':>6}  {'':>6}  "
                  f"{'':>6}  {r['limit_text']:>16}  {r['load_before']}->{r['load_after']}  - "
                  f"{verdict}", file=stream)
            continue
        print(f"{r['name']:<{w}}  {cell(r['command']):>22}  {cell(r['reference']):>22}  "
              f"{r['ratio_median']:6.3f}  {r['ratio_min']:6.3f}  {r['ratio_cpu']:6.3f}  "
              f"{r['limit_text']:>16}  {r['load_before']}->{r['load_after']}  "
              f"{r['reference_name']} {verdict}", file=stream)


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


# -- bench run, regress, diagnose, --help (issue 18 items 1, 3, 4, 5) ------------------------------
def case_entries(cases: list[Path] | None = None) -> list[Entry]:
    """``bench run CASE`` (recording on, as shipped) against the import floor; roll_lqg first."""
    import yaml

    paths = cases or sorted(p for p in (ROOT / "testcases").glob("*.yaml") if p.name != "specs.yaml")
    out = []
    for p in paths:
        if p.stem == "roll_lqg":
            out.insert(0, Entry("bench run roll_lqg", [BENCH, "run", str(p)], {"floor": FLOOR}, 2.0))
            continue
        duration = float(yaml.safe_load(p.read_text())["duration_s"])
        out.append(Entry(f"bench run {p.stem}", [BENCH, "run", str(p)], {"floor": FLOOR}, 2.5,
                         offset_s=duration / 30))
    return out


def regress_entry(target: Path, html: Path) -> Entry:
    """``bench regress --workers 2`` against ``bench regress`` serial (<= serial / 1.6)."""
    serial = [BENCH, "regress", str(target), "--html", str(html)]
    return Entry("bench regress --workers 2", serial + ["--workers", "2"], {"serial": serial}, 1 / 1.6)


#: free-response windows of the 1 s record [s] (the default 1 s needs a record of two)
WINDOW_S = 0.4


def diagnose_entry(tmp: Path) -> Entry:
    """``bench diagnose`` of a 1 s record (truth simulator, a 20 ms input delay) against the floor."""
    from bench.diagnose.core import diagnose
    from bench.plants.cards import ModelCard, write_card
    from benchmarks.truthsim import TruthSpec, simulate, simulate_signals, write_csv

    card = ModelCard(kind="transfer_function", name="roll_axis", input="u", output="roll",
                     num=[2687.0], den=[1.0, 15.36, 0.0, 0.0])
    spec = TruthSpec(name="record_1s", category="delay", seed=3, effects={"input_delay": 0.02},
                     duration_s=1.0)
    data = write_csv(tmp / "record_1s.csv", simulate(spec))
    write_card(card, tmp / "card.yaml")
    sig = simulate_signals(spec)
    compute = []
    for _ in range(3):
        t0 = time.perf_counter()
        diagnose(card, sig, window_s=WINDOW_S)
        compute.append(time.perf_counter() - t0)
    return Entry("bench diagnose (1 s record)",
                 [BENCH, "diagnose", "--model", str(tmp / "card.yaml"), "--data", str(data), "--json",
                  "--window-s", repr(WINDOW_S)], {"floor": FLOOR}, 1.5, offset_s=min(compute))


def help_entries() -> list[Entry]:
    """``bench --help`` and the ``--help`` of every command and subcommand (<= 0.3 s each)."""
    import click

    from bench.cli import COMMANDS, cli

    out = [Entry("bench --help", [BENCH, "--help"], offset_s=0.3)]
    ctx = click.Context(cli)
    for name in sorted(COMMANDS):
        out.append(Entry(f"bench {name} --help", [BENCH, name, "--help"], offset_s=0.3))
        cmd = cli.get_command(ctx, name)
        if isinstance(cmd, click.Group):
            out += [Entry(f"bench {name} {sub} --help", [BENCH, name, sub, "--help"], offset_s=0.3)
                    for sub in sorted(cmd.list_commands(ctx))]
    return out


def summary(rows: list[dict]) -> dict:
    """The figures issue 18 sets targets on (items 1, 3, 4, 5), from :func:`time_processes` rows."""
    ok = [r for r in rows if "error" not in r]
    by = {r["name"]: r for r in ok}
    out = {}
    floors = [r["reference"]["median_s"] for r in ok if r["reference_name"] == "floor"]
    if floors:
        out["floor_s"] = statistics.median(floors)
    if "bench run roll_lqg" in by:
        r = by["bench run roll_lqg"]
        out["run_roll_lqg_s"], out["run_roll_lqg_over_floor"] = r["command"]["median_s"], r["value"]
    cases = [r for n, r in by.items() if n.startswith("bench run ") and n != "bench run roll_lqg"]
    if cases:
        worst = max(cases, key=lambda r: r["value"])  # (median - simulated / 30) / floor
        out["run_other_cases"] = len(cases)
        out["run_other_worst"], out["run_other_worst_over_floor"] = worst["name"][10:], worst["value"]
        out["run_other_misses"] = [r["name"][10:] for r in cases if r["ok"] is False]
    if "bench regress --workers 2" in by:
        r = by["bench regress --workers 2"]
        out["regress_serial_s"] = r["reference"]["median_s"]
        out["regress_serial_cpu_s"] = r["reference"]["cpu_median_s"]
        out["regress_workers2_s"] = r["command"]["median_s"]
        out["regress_speedup_workers2"] = 1 / r["ratio_median"]
        # the cores the two workers got: CPU seconds of all their processes per wall second
        out["regress_workers2_cores"] = r["command"]["cpu_median_s"] / r["command"]["median_s"]
        out["regress_load"] = r["load_before"]
    if "bench diagnose (1 s record)" in by:
        r = by["bench diagnose (1 s record)"]
        out["diagnose_s"], out["diagnose_compute_s"] = r["command"]["median_s"], r["offset_s"]
        out["diagnose_startup_over_floor"] = r["value"]  # (median - compute) / floor
    helps = [r for n, r in by.items() if n.endswith("--help")]
    if helps:
        slow = max(helps, key=lambda r: r["command"]["median_s"])
        out["help_count"], out["help_max_s"], out["help_slowest"] = (
            len(helps), slow["command"]["median_s"], slow["name"])
    out["errors"] = [r["name"] for r in rows if "error" in r]
    return out


def why_workers_missed(s: dict) -> str | None:
    """Why ``--workers 2`` missed 1.6x, in measured terms (None when it did not miss)."""
    if s.get("regress_speedup_workers2") is None or s["regress_speedup_workers2"] >= 1.6:
        return None
    return (f"--workers 2 gave {s['regress_speedup_workers2']:.2f}x: the two workers got "
            f"{s['regress_workers2_cores']:.2f} of {os.cpu_count()} cores (their CPU s / wall s; "
            f"1.6x needs >= 1.6 plus their start-up) at load average {s['regress_load']}; "
            f"serial used {s['regress_serial_cpu_s']:.1f} CPU s in {s['regress_serial_s']:.1f} s")


def entries(tmp: Path, *, quick: bool = False, only: str | None = None) -> list[Entry]:
    """Every entry (``quick``: fewer, shorter), or the ``only`` kind: fmu, run, regress, diagnose,
    help."""
    kinds = {"fmu": lambda: fmu_run_entries(tmp, stop=20.0 if quick else 100.0),
             "run": lambda: case_entries()[:2 if quick else None],
             "diagnose": lambda: [diagnose_entry(tmp)],
             "help": lambda: help_entries()[:2 if quick else None],
             "regress": lambda: [] if quick else [regress_entry(ROOT / "testcases", tmp / "r.html")]}
    return [e for kind, make in kinds.items() if only in (None, kind) for e in make()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="timed runs after the warm-up (>= 5)")
    ap.add_argument("--quick", action="store_true", help="fewer and shorter entries")
    ap.add_argument("--only", choices=("fmu", "run", "regress", "diagnose", "help"))
    ap.add_argument("--reference-fmus", default=None,
                    help="Reference-FMUs tree with build2/build3 (default $BENCH_REFERENCE_FMUS)")
    a = ap.parse_args(argv)
    if a.reference_fmus:
        os.environ["BENCH_REFERENCE_FMUS"] = a.reference_fmus
    with tempfile.TemporaryDirectory(prefix="bench-commands-") as tmp:
        rows = time_processes(entries(Path(tmp), quick=a.quick, only=a.only), runs=a.runs)
    s = summary(rows)
    for k, v in s.items():
        print(f"  {k}: {v:.3f}" if isinstance(v, float) else f"  {k}: {v}")
    why = why_workers_missed(s)
    if why:
        print("  " + why)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
