"""FMU stepping overhead: ``python benchmarks/fmu_stepping.py [FMU] [--stop-time 10 --step 1e-3]``.

One FMU (default: the lag test FMU, ``fmus/lag.fmu``, built if needed; pass the quadrotor FMU
later) runs open-loop for ``--stop-time`` seconds at ``--step``, with every output recorded into
memory, three ways in this process:

1. the bench: :class:`~bench.cosim.master.Master` with one :class:`~bench.blocks.fmu.FMUBlock`
   (``RunResult.wall_s``: the stepping loop only);
2. ``fmpy.simulate_fmu`` on an already extracted and instantiated FMU (``fmu_instance``), same
   step, output interval = step;
3. a bare Python loop: raw ``fmi2DoStep``/``fmi2GetReal`` (FMI 3: ``fmi3DoStep``/
   ``fmi3GetFloat64``) with prebuilt ctypes arguments, outputs copied into a preallocated numpy
   history -- two foreign calls per step and nothing else.

The bench's FMU block makes one foreign call per tick when the C accelerator
(``fmus/common/stepper.c``, compiled on first use) is available, so it can beat the bare loop;
``--no-stepper`` measures the pure-ctypes path (three raw calls per tick).

Loading and instantiation are excluded everywhere.  Prints the best of ``--repeat`` runs, the
ratios and the per-step overhead above the bare loop.  Target (issue 2): bench <= 0.5 x FMPy.
Never asserts: timings are reported, not tested.
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run_bench(path, stop, h, start):
    from bench.blocks.fmu import FMUBlock
    from bench.cosim.master import Master
    from bench.cosim.system import System

    block = FMUBlock("plant", path, start=start)
    system = System(step_s=h)
    system.add(block)
    master = Master(system)
    result = master.run(stop, history=True)
    return result.wall_s, result.signals[:, -1]


def run_fmpy(path, stop, h, start):
    import fmpy
    from fmpy import read_model_description

    unzipdir = tempfile.mkdtemp(prefix="bench-bm-")
    try:
        fmpy.extract(str(path), unzipdir)
        md = read_model_description(unzipdir, validate=False)
        fmu = fmpy.instantiate_fmu(unzipdir, md, "CoSimulation")
        outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        t0 = time.perf_counter()
        res = fmpy.simulate_fmu(unzipdir, model_description=md, fmu_instance=fmu, stop_time=stop,
                                step_size=h, output_interval=h, start_values=dict(start),
                                output=outputs)
        wall = time.perf_counter() - t0
        fmu.freeInstance()
        return wall, np.array([res[n][-1] for n in outputs], dtype=float)
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)


def run_bare(path, stop, h, start):
    """doStep + get every output per step, raw ctypes, nothing else."""
    import fmpy
    from fmpy import read_model_description
    from fmpy.simulation import apply_start_values

    unzipdir = tempfile.mkdtemp(prefix="bench-bm-")
    try:
        fmpy.extract(str(path), unzipdir)
        md = read_model_description(unzipdir, validate=False)
        fmu = fmpy.instantiate_fmu(unzipdir, md, "CoSimulation")
        v3 = md.fmiVersion.startswith("3")
        outs = [v for v in md.modelVariables if v.causality == "output"
                and v.type in ("Real", "Float64")]
        if v3:
            fmu.enterInitializationMode(startTime=0.0)
        else:
            fmu.setupExperiment(startTime=0.0)
        apply_start_values(fmu, md, dict(start))
        if not v3:
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        n = round(stop / h)
        vrs = (ctypes.c_uint32 * len(outs))(*[v.valueReference for v in outs])
        values = (ctypes.c_double * len(outs))()
        view = np.ctypeslib.as_array(values)
        hist = np.empty((n + 1, len(outs)))
        # raw function objects without argtypes and prebuilt ctypes arguments: the cheapest a
        # Python ctypes loop gets (fmpy's own function objects convert every argument per call)
        proto = ctypes.CFUNCTYPE(ctypes.c_int)

        def raw(fn):
            return proto(ctypes.cast(fn, ctypes.c_void_p).value)

        inst = ctypes.c_void_p(fmu.component)
        tc, hc = ctypes.c_double(0.0), ctypes.c_double(h)
        nout = ctypes.c_size_t(len(outs))
        if v3:
            do_step, get = raw(fmu.dll.fmi3DoStep), raw(fmu.dll.fmi3GetFloat64)
            flags = [ctypes.c_bool() for _ in range(3)]
            last = ctypes.c_double()
            step_args = (inst, tc, hc, ctypes.c_bool(True), *[ctypes.byref(f) for f in flags],
                         ctypes.byref(last))
            get_args = (inst, vrs, nout, values, nout)
        else:
            do_step, get = raw(fmu.dll.fmi2DoStep), raw(fmu.dll.fmi2GetReal)
            step_args = (inst, tc, hc, ctypes.c_int(1))
            get_args = (inst, vrs, nout, values)
        get(*get_args)
        hist[0] = view
        t0 = time.perf_counter()
        for k in range(n):
            tc.value = k * h
            do_step(*step_args)
            get(*get_args)
            hist[k + 1] = view
        wall = time.perf_counter() - t0
        fmu.terminate()
        fmu.freeInstance()
        return wall, hist[-1]
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("fmu", nargs="?", default=str(ROOT / "fmus" / "lag.fmu"))
    ap.add_argument("--stop-time", type=float, default=10.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--start", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--no-stepper", action="store_true", help="FMU block without the C accelerator")
    args = ap.parse_args(argv)
    if args.no_stepper:
        from bench.blocks.fmu import FMUBlock

        FMUBlock.use_stepper = False
    from bench.blocks.fmu_build import ensure_fmu

    path = ensure_fmu(args.fmu)
    start = {}
    for item in args.start:
        k, _, v = item.partition("=")
        start[k] = float(v)
    if not start and Path(path).name.startswith("lag"):
        start = {"u": 1.0}
    n = round(args.stop_time / args.step)
    best, finals = {}, {}
    for name, fn in (("bench", run_bench), ("fmpy", run_fmpy), ("bare", run_bare)):
        walls = []
        for _ in range(args.repeat):
            wall, final = fn(path, args.stop_time, args.step, start)
            walls.append(wall)
        best[name], finals[name] = min(walls), final
    print(f"{path.name}: {args.stop_time:g} s at {args.step:g} s = {n} steps, all outputs in memory, "
          f"best of {args.repeat}")
    print(f"{'runner':8s} {'wall [ms]':>10s} {'per step [us]':>14s} {'vs fmpy':>8s} {'vs bare':>8s}")
    for name in ("bench", "fmpy", "bare"):
        w = best[name]
        print(f"{name:8s} {w * 1e3:10.1f} {w / n * 1e6:14.2f} {w / best['fmpy']:8.3f} "
              f"{w / best['bare']:8.2f}")
    over = (best["bench"] - best["bare"]) / n * 1e6
    print(f"bench overhead above the bare loop: {over:.2f} us/step; "
          f"bench/fmpy = {best['bench'] / best['fmpy']:.3f} (target <= 0.5)")
    d_fmpy = float(np.max(np.abs(finals["bench"] - finals["fmpy"]))) if finals["fmpy"].size else 0.0
    d_bare = float(np.max(np.abs(finals["bench"][:finals["bare"].size] - finals["bare"]))) \
        if finals["bare"].size else 0.0
    print(f"final outputs: max |bench - fmpy| = {d_fmpy:.3g}, max |bench - bare| = {d_bare:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
