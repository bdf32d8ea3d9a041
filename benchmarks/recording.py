"""Recording cost: ``python benchmarks/recording.py [--case testcases/roll_lqg.yaml] [--repeat 3]``.

Prints (never asserts) two figures of issue 6:

* **µs per message, all-in**: (wall of the recorded run, including the final flush and summary,
  minus wall of the same run unrecorded) / messages written (target <= 6 µs);
* **recorded vs unrecorded**: real-time factor of both runs and their ratio (target: roll_lqg fully
  recorded >= 30x real time);

plus the recorder alone (ticks fed straight to ``Recorder.tick`` from a fixed buffer the size of
the system's, no blocks stepping), which is the floor of the first figure.

The closed loop is roll_lqg through the case builder (bench.cases) when it can be built; otherwise
a representative loop of basic blocks with the same shape (1 kHz plant, 100 Hz controller, 60 ms
delay, sensor noise).  The output says which one was measured.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def roll_lqg(case_file):
    """(system factory, duration) of the case, or raise if the case cannot be built here."""
    from bench.cases.build import build_case
    from bench.cases.schema import load_case

    case = load_case(case_file)
    build_case(case, case_file)  # fail early, before timing anything

    return (lambda: build_case(case, case_file).system), case.duration_s


def representative():
    """A loop of basic blocks shaped like roll_lqg: ref -> controller (100 Hz) -> delay -> plant."""
    from bench.blocks.delay import Delay
    from bench.blocks.lti import LTI
    from bench.blocks.math import Sum
    from bench.blocks.noise import Noise
    from bench.blocks.sources import Step
    from bench.cosim.system import System

    def make():
        s = System(step_s=1e-3)
        s.add(Step("ref", time_s=1.0, initial=0.0, final=0.1745))
        s.add(Sum("error", signs="+-"))
        # lead compensator on the error (ours), at 100 Hz
        s.add(LTI("controller", num=[0.8, 2.0], den=[0.05, 1.0], period_ticks=10))
        s.add(Delay("delay", delay_s=0.06))
        # eq. (28): roll 2687 / (s^2 (s + 15.36)), scaled into rad per normalised torque
        s.add(LTI("plant", num=[2687.0], den=[1.0, 15.36, 0.0, 0.0]))
        s.add(Noise("sensor_angle", variance=2.5e-4, seed=1, period_ticks=10))
        s.add(Sum("measured", signs="++"))
        s.connect("ref.y", "error.u1")
        s.connect("measured.y", "error.u2")
        s.connect("error.y", f"controller.{s.blocks['controller'].inputs[0].name}")
        s.connect(f"controller.{s.blocks['controller'].outputs[0].name}", "delay.u")
        s.connect("delay.y", f"plant.{s.blocks['plant'].inputs[0].name}")
        s.connect(f"plant.{s.blocks['plant'].outputs[0].name}", "measured.u1")
        s.connect("sensor_angle.y", "measured.u2")
        return s

    return make, 6.0


def run(make, duration, *, recorded: bool, path: Path | None = None):
    """(wall s, CPU s, messages, chunks) of one run, recorder close included."""
    from bench.cosim.master import Master
    from bench.recording.recorder import Recorder

    master = Master(make())
    rec = Recorder(path) if recorded else None
    t0, c0 = time.perf_counter(), time.process_time()
    master.run(duration, history=False, observers=[rec] if rec else [])
    if rec:
        rec.close()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return wall, cpu, (rec.message_count if rec else 0), (rec.chunk_count if rec else 0)


def recorder_alone(make, duration, path: Path) -> tuple[float, int]:
    """CPU µs per message of the recorder fed a fixed buffer (no blocks stepping)."""
    from bench.cosim.master import Master
    from bench.recording.recorder import Recorder

    master = Master(make())
    rec = Recorder(path)
    rec.start(master)
    Y = master.Y.copy()
    n = round(duration / master.h)
    c0 = time.process_time()
    for k in range(n + 1):
        rec.tick(k, k * master.h, Y)
    rec.close()
    cpu = time.process_time() - c0
    return cpu / rec.message_count * 1e6, rec.message_count


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default=str(ROOT / "testcases" / "roll_lqg.yaml"))
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs")
    args = ap.parse_args(argv)
    try:
        make, duration = roll_lqg(args.case)
        which = f"roll_lqg ({args.case})"
    except Exception as exc:  # the case runner or its plant may not be available
        make, duration = representative()
        which = f"representative basic-block loop (roll_lqg unavailable: {type(exc).__name__}: {exc})"
    tmp = Path(tempfile.mkdtemp())
    bare = [run(make, duration, recorded=False) for _ in range(args.repeat)]
    recs = [run(make, duration, recorded=True, path=tmp / "run.mcap") for _ in range(args.repeat)]
    bare_wall, bare_cpu = min(b[0] for b in bare), min(b[1] for b in bare)
    rec_wall, rec_cpu = min(r[0] for r in recs), min(r[1] for r in recs)
    _, _, msgs, chunks = recs[0]
    alone, n_alone = min(recorder_alone(make, duration, tmp / "alone.mcap") for _ in range(args.repeat))
    size = (tmp / "run.mcap").stat().st_size
    print(f"system: {which}; {duration:g} s simulated at 1 kHz, best of {args.repeat}")
    print(f"messages recorded: {msgs} in {chunks} chunks, {size / 1e6:.2f} MB (zstd)")
    print("(CPU time of this process, which a busy shared machine disturbs less than wall time)")
    print(f"unrecorded: {bare_wall:.3f} s wall = {duration / bare_wall:.1f}x real time "
          f"(CPU {bare_cpu:.3f} s = {duration / bare_cpu:.1f}x)")
    print(f"recorded:   {rec_wall:.3f} s wall = {duration / rec_wall:.1f}x real time "
          f"(CPU {rec_cpu:.3f} s = {duration / rec_cpu:.1f}x; target >= 30x)")
    print(f"recorded / unrecorded: {rec_wall / bare_wall:.2f} wall, {rec_cpu / bare_cpu:.2f} CPU")
    print(f"all-in cost: {(rec_cpu - bare_cpu) / msgs * 1e6:.2f} us CPU per message "
          f"({(rec_wall - bare_wall) / msgs * 1e6:.2f} us wall; target <= 6 us)")
    print(f"recorder alone: {alone:.2f} us CPU per message ({n_alone} messages, no blocks stepping)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
