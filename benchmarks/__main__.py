"""Every performance figure the project promises, side by side: ``python -m benchmarks [--quick]``.

Runs each part in its own child process (``python -m benchmarks --part NAME --json``) with a wall
time budget -- a part that overruns is reported as a miss, not waited for, and a crash in one
(an FMU, a Dask worker) cannot take the others down -- then prints one table on stderr-free stdout
and writes ``benchmarks/results.json`` (gitignored).  Ratios, not bare times, wherever the issue
sets a target: the machine (2 cores, shared) is noisy, and ratios measured back to back in one
process move much less than absolute times.  Never asserts.

Parts (issue 10) and their figures:

========== ==================================================================== ===========
part       figure                                                               target
========== ==================================================================== ===========
fmu        quadrotor FMU, 10 s at 1 ms, all outputs in memory: bench / fmpy       <= 0.5
           (``simulate_fmu``); µs per step above a bare ctypes doStep loop
closed     roll_lqg at 1 kHz unrecorded: real-time factor; / plant-only floor   >= 200x; <= 3x
           fully recorded to MCAP: real-time factor                             >= 30x
recording  all-in CPU µs per MCAP message on roll_lqg                           <= 6 µs
scale      testcases/ suite: serial / 2 local workers; Dask 2 workers overhead  >= 1.6x; <= 15 %
sweep      Monte Carlo, 200 samples of roll_lqg on 2 workers: samples/s         (reported)
diagnose   concealed truth-simulator records: CPU s per record (40 s / 200 Hz)  <= 10 s
hil        1 kHz loop: jitter p99 and misses, pacer only and emulated rig       (reported)
commands   whole commands as processes (``benchmarks/commands.py``), median of 5
           runs after a warm-up: ``bench fmu run`` to CSV / FMPy (quadrotor;          <= 0.5
           VanDerPol FMI 2/3 with ``BENCH_REFERENCE_FMUS``); ``bench run roll_lqg`` /  <= 2.0
           the import floor; every other case: (wall - sim/30) / floor;                <= 2.5
           ``bench regress`` serial; its speed-up with ``--workers 2``;                <= 6 s; >= 1.6x
           ``bench diagnose`` of a 1 s record: (wall - compute) / floor;              <= 1.5
           every ``--help``                                                            <= 0.3 s
========== ==================================================================== ===========

``--quick`` shortens every part (fewer repeats, shorter runs, 4 cases, 20 samples, 1 record,
1 kHz HIL only) to stay under 2 minutes; the full run stays under 10.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results.json"

#: part -> (budget full [s], budget quick [s]); budgets sum to < 10 min (full), < 2 min (quick)
BUDGETS = {
    "fmu": (50, 8),
    "closed": (80, 12),
    "recording": (50, 10),
    "scale": (180, 40),
    "sweep": (120, 28),
    "diagnose": (60, 12),
    "hil": (40, 8),
    "commands": (1200, 180),
}


# -- parts (run in the child process) ---------------------------------------------------------
def part_fmu(quick: bool) -> dict:
    from bench.blocks.fmu_build import ensure_fmu
    from benchmarks.fmu_stepping import run_bare, run_bench, run_fmpy

    path = ensure_fmu(ROOT / "fmus" / "quadrotor.fmu")
    stop, h, repeat = (2.0 if quick else 10.0), 1e-3, (1 if quick else 3)
    best = {}
    for name, fn in (("bench", run_bench), ("fmpy", run_fmpy), ("bare", run_bare)):
        best[name] = min(fn(path, stop, h, {})[0] for _ in range(repeat))
    n = round(stop / h)
    return {"steps": n, "bench_us_per_step": best["bench"] / n * 1e6,
            "fmpy_us_per_step": best["fmpy"] / n * 1e6, "bare_us_per_step": best["bare"] / n * 1e6,
            "bench_vs_fmpy": best["bench"] / best["fmpy"],
            "overhead_vs_bare_us": (best["bench"] - best["bare"]) / n * 1e6}


def part_closed(quick: bool) -> dict:
    from benchmarks.closed_loop import measure

    return measure(ROOT / "testcases" / "roll_lqg.yaml", repeat=1 if quick else 3)


def part_recording(quick: bool) -> dict:
    import tempfile

    from benchmarks.recording import roll_lqg, run

    make, duration = roll_lqg(str(ROOT / "testcases" / "roll_lqg.yaml"))
    repeat = 1 if quick else 3
    tmp = Path(tempfile.mkdtemp())
    bare = [run(make, duration, recorded=False) for _ in range(repeat)]
    recs = [run(make, duration, recorded=True, path=tmp / "run.mcap") for _ in range(repeat)]
    bare_cpu, rec_cpu = min(b[1] for b in bare), min(r[1] for r in recs)
    msgs = recs[0][2]
    return {"messages": msgs, "us_cpu_per_message": (rec_cpu - bare_cpu) / msgs * 1e6,
            "rtf_recorded_cpu": duration / rec_cpu, "recorded_over_unrecorded_cpu": rec_cpu / bare_cpu}


def part_scale(quick: bool) -> dict:
    from benchmarks.regress import measure

    return measure(ROOT / "testcases", quick=quick)


def part_sweep(quick: bool) -> dict:
    from benchmarks.sweep import measure

    return measure(ROOT / "testcases" / "roll_lqg.yaml", samples=20 if quick else 200, workers=2)


def part_diagnose(quick: bool) -> dict:
    from bench.diagnose.core import diagnose
    from benchmarks.diagnose import CARD, score
    from benchmarks.truthsim import simulate_signals
    from benchmarks.truthsim.concealed import SET

    # a fixed spread of the concealed set: the first record of each category (quick: two of them)
    seen, items = set(), []
    for item in SET:
        if item.spec.category not in seen:
            seen.add(item.spec.category)
            items.append(item)
    items = items[:1] if quick else items
    cpu, right, forty = [], 0, []
    for item in items:
        sig = simulate_signals(item.spec)
        doc = diagnose(CARD, sig).to_json()
        cpu.append(doc["cpu_s"])
        right += bool(score(item, doc)["right"])
        if abs(doc["record"]["duration_s"] - 40.0) < 1e-6:
            forty.append(doc["cpu_s"])
    return {"records": len(items), "right": right, "cpu_s_mean": sum(cpu) / len(cpu),
            "cpu_s_max": max(cpu), "cpu_s_max_40s_record": max(forty) if forty else None}


def part_hil(quick: bool) -> dict:
    import tempfile

    from benchmarks.hil_timing import emulated, pacer_only

    out = {}
    duration = 1.5 if quick else 4.0
    with tempfile.TemporaryDirectory() as tmp:
        for rate in ((1000.0,) if quick else (100.0, 1000.0)):
            for name, fn in (("pacer", lambda r: pacer_only(r, duration)),
                             ("rig", lambda r: emulated(r, duration, Path(tmp)))):
                st, _ = fn(rate)
                out[f"{name}_{int(rate)}hz"] = {"p99_us": st.lateness_p99_us, "max_us": st.lateness_max_us,
                                               "misses": st.misses, "periods": st.periods,
                                               "notes": list(st.notes)}
    return out


def part_commands(quick: bool) -> dict:
    import tempfile

    from benchmarks.commands import entries, summary, time_processes, why_workers_missed

    with tempfile.TemporaryDirectory(prefix="bench-commands-") as tmp:
        rows = time_processes(entries(Path(tmp), quick=quick), runs=5, stream=sys.stderr)
    s = summary(rows)
    return {"rows": rows, "summary": s, "why_workers_missed": why_workers_missed(s)}


PARTS = {"fmu": part_fmu, "closed": part_closed, "recording": part_recording, "scale": part_scale,
         "sweep": part_sweep, "diagnose": part_diagnose, "hil": part_hil, "commands": part_commands}


# -- the table ---------------------------------------------------------------------------------
def _rows(res: dict) -> list[tuple[str, str, str, str]]:
    """(figure, value, target, verdict) rows from the parts' results."""
    rows = []

    def get(part, *keys):
        r = res.get(part, {})
        if r.get("status") != "ok":
            return None
        v = r["figures"]
        for k in keys:
            if isinstance(v, list):
                v = v[k] if isinstance(k, int) and k < len(v) else None
            else:
                v = v.get(k) if isinstance(v, dict) else None
        return v

    def add(name, part, keys, fmt, target=None, ok=None):
        v = get(part, *keys)
        st = res.get(part, {}).get("status", "skipped")
        if v is None:
            missed = target and st not in ("ok", "skipped")  # an error or overrun misses its target
            rows.append((name, st if st != "ok" else "-", target or "", "MISS" if missed else ""))
            return
        verdict = "" if ok is None else ("ok" if ok(v) else "MISS")
        rows.append((name, fmt.format(v), target or "", verdict))

    add("FMU stepping: bench / fmpy.simulate_fmu", "fmu", ["bench_vs_fmpy"], "{:.3f}", "<= 0.5",
        lambda v: v <= 0.5)
    add("FMU stepping: overhead vs bare ctypes [us/step]", "fmu", ["overhead_vs_bare_us"], "{:+.2f}")
    add("FMU stepping: bench [us/step]", "fmu", ["bench_us_per_step"], "{:.2f}")
    add("roll_lqg unrecorded: real-time factor", "closed", ["rtf_unrecorded"], "{:.0f}x", ">= 200x",
        lambda v: v >= 200)
    add("roll_lqg unrecorded / plant-only floor", "closed", ["ratio_to_plant_floor"], "{:.2f}", "<= 3",
        lambda v: v <= 3)
    add("roll_lqg plant-only floor: real-time factor", "closed", ["rtf_plant_only"], "{:.0f}x")
    add("roll_lqg recorded: real-time factor", "closed", ["rtf_recorded"], "{:.0f}x", ">= 30x",
        lambda v: v >= 30)
    add("recording: CPU per message [us]", "recording", ["us_cpu_per_message"], "{:.2f}", "<= 6",
        lambda v: v <= 6)
    add("scale-out: serial / 2 workers", "scale", ["speedup_workers2"], "{:.2f}x", ">= 1.6x",
        lambda v: v >= 1.6)
    add("scale-out: Dask overhead over 2 local workers", "scale", ["dask_overhead"], "{:+.1%}", "<= 15 %",
        lambda v: v <= 0.15)
    add("scale-out: identical metrics serial/local/Dask", "scale", ["identical_metrics"], "{}", "True",
        lambda v: v is True)
    add("Monte Carlo roll_lqg: samples/s (2 workers)", "sweep", ["samples_per_s"], "{:.2f}")
    add("Monte Carlo: per sample / one nominal run", "sweep", ["per_sample_vs_single"], "{:.2f}")
    add("Monte Carlo: pass probability", "sweep", ["pass_probability"], "{:.3f}")
    add("diagnose: CPU s per record (max)", "diagnose", ["cpu_s_max"], "{:.2f}")
    add("diagnose: CPU s, 40 s / 200 Hz record", "diagnose", ["cpu_s_max_40s_record"], "{:.2f}", "<= 10",
        lambda v: v <= 10)
    add("diagnose: right effect set", "diagnose", ["right"], "{}")
    for i, r in enumerate((res.get("commands", {}).get("figures") or {}).get("rows", [])):
        if not r["name"].startswith("bench fmu run"):
            continue  # the other commands: one summary row each, below
        if "error" in r:
            rows.append((f"{r['name']}: whole process", "error", "<= 0.5", "MISS"))
            continue
        add(f"{r['name']} / {r['reference_name']} (whole processes)", "commands",
            ["rows", i, "ratio_median"], "{:.3f}", "<= 0.5" if r.get("target") else None,
            (lambda v: v <= 0.5) if r.get("target") else None)
    for err in [e for e in get("commands", "summary", "errors") or [] if not e.startswith("bench fmu")]:
        rows.append((f"{err}: whole process", "error", "", "MISS"))
    add("import floor (numpy, scipy.linalg, fmpy, mcap, yaml, pydantic) [s]", "commands",
        ["summary", "floor_s"], "{:.2f}")
    add("bench run roll_lqg (recorded) / import floor", "commands", ["summary", "run_roll_lqg_over_floor"],
        "{:.2f}", "<= 2.0", lambda v: v <= 2.0)
    add("bench run, other cases: worst (wall - sim/30) / floor", "commands",
        ["summary", "run_other_worst_over_floor"], "{:.2f}", "<= 2.5", lambda v: v <= 2.5)
    add("bench run, other cases: worst case", "commands", ["summary", "run_other_worst"], "{}")
    add("bench regress testcases/ serial [s]", "commands", ["summary", "regress_serial_s"], "{:.1f}",
        "<= 6 s", lambda v: v <= 6)
    add("bench regress --workers 2: speed-up over serial", "commands",
        ["summary", "regress_speedup_workers2"], "{:.2f}x", ">= 1.6x", lambda v: v >= 1.6)
    add("bench regress --workers 2: cores the workers got", "commands",
        ["summary", "regress_workers2_cores"], "{:.2f}")
    add("bench diagnose, 1 s record: (wall - compute) / floor", "commands",
        ["summary", "diagnose_startup_over_floor"], "{:.2f}", "<= 1.5", lambda v: v <= 1.5)
    add("bench ... --help: slowest [s]", "commands", ["summary", "help_max_s"], "{:.2f}", "<= 0.3 s",
        lambda v: v <= 0.3)
    add("bench ... --help: slowest command", "commands", ["summary", "help_slowest"], "{}")
    for key in sorted((res.get("hil", {}).get("figures") or {})):
        add(f"HIL {key.replace('_', ' ')}: jitter p99 [us]", "hil", [key, "p99_us"], "{:.0f}")
        add(f"HIL {key.replace('_', ' ')}: misses", "hil", [key, "misses"], "{}")
    return rows


def _machine() -> dict:
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(), "loadavg_at_start": load}


def run_all(quick: bool, only: list[str] | None = None) -> dict:
    out = {"date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), "quick": quick,
           "machine": _machine(), "parts": {}}
    t_all = time.perf_counter()
    for name in only or PARTS:
        budget = BUDGETS[name][1 if quick else 0]
        cmd = [sys.executable, "-m", "benchmarks", "--part", name] + (["--quick"] if quick else [])
        print(f"[{name}] budget {budget} s ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=budget)
            wall = time.perf_counter() - t0
            lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
            if proc.returncode == 0 and lines:
                entry = {"status": "ok", "wall_s": wall, "figures": json.loads(lines[-1])}
            else:
                tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
                entry = {"status": f"error (rc {proc.returncode})", "wall_s": wall, "error": tail}
        except subprocess.TimeoutExpired:
            entry = {"status": f"over budget ({budget} s)", "wall_s": time.perf_counter() - t0}
        out["parts"][name] = entry
        print(f"[{name}] {entry['status']} in {entry['wall_s']:.1f} s", file=sys.stderr, flush=True)
    out["wall_s"] = time.perf_counter() - t_all
    out["rows"] = [dict(zip(("figure", "value", "target", "verdict"), r)) for r in _rows(out["parts"])]
    return out


def print_table(out: dict, stream=None) -> None:
    stream = stream or sys.stdout
    m = out["machine"]
    print(f"bench performance, {out['date']}{' (quick)' if out['quick'] else ''}: {m['cpus']} CPUs, "
          f"{m['platform']}, Python {m['python']}, load {m['loadavg_at_start']}; "
          f"total {out['wall_s']:.0f} s", file=stream)
    w = max(len(r["figure"]) for r in out["rows"])
    print(f"{'figure':<{w}}  {'value':>12}  {'target':>8}  verdict", file=stream)
    for r in out["rows"]:
        print(f"{r['figure']:<{w}}  {r['value']:>12}  {r['target']:>8}  {r['verdict']}", file=stream)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced version (under 2 minutes)")
    ap.add_argument("--only", nargs="+", choices=sorted(PARTS), help="run only these parts")
    ap.add_argument("--part", choices=sorted(PARTS), help=argparse.SUPPRESS)  # child process
    ap.add_argument("--json", action="store_true",
                    help="print results.json to stdout instead of the table")
    ap.add_argument("-o", "--output", default=str(RESULTS),
                    help="results file (default benchmarks/results.json)")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    if a.part:
        print(json.dumps(PARTS[a.part](a.quick), default=float))
        return 0
    out = run_all(a.quick, a.only)
    Path(a.output).write_text(json.dumps(out, indent=2, default=float) + "\n")
    if a.json:
        print(json.dumps(out, default=float))
    else:
        print_table(out)
        print(f"written {a.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
