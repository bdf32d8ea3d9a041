"""Recording cost: ``python benchmarks/recording.py [--case testcases/roll_lqg.yaml] [--repeat 3]``.

Prints (never asserts) two figures of issue 6:

* **µs per message, all-in**: (wall of the recorded run, including the final flush and summary,
  minus wall of the same run unrecorded) / messages written (target <= 6 µs);
* **recorded vs unrecorded**: real-time factor of both runs and their ratio (target: roll_lqg fully
  recorded >= 30x real time);

plus the recorder alone (ticks fed straight to ``Recorder.tick`` from a fixed buffer the size of
the system's, no blocks stepping), which is the floor of the first figure.

Reading (issue 17 item 4: the reader keeps its own struct walk of message heads inside a chunk only
if it is measurably faster than the ``mcap`` library's public API): every message of the recorded
log read by bench's reader (``Log.iter_raw``: the library parses and decompresses each chunk,
``index_chunk`` walks the message heads); the chunks alone walked by ``index_chunk`` and by the
library's ``breakup_chunk`` (a ``Message`` object per record: the public alternative); the
library's ``make_reader().iter_messages()``; and ``bench log info`` as a process, which is what a
user runs.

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


def reading(path: Path, repeat: int) -> dict[str, float]:
    """Best-of-``repeat`` CPU seconds to read every message of ``path`` three ways (see the doc)."""
    import subprocess

    from mcap.reader import make_reader
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    from bench.recording import scan as scan_mod
    from bench.recording.mcapfile import MSG_HEAD_SIZE, index_chunk
    from bench.recording.reader import Log

    def ours():
        return sum(1 for _ in Log(path).iter_raw())

    with path.open("rb") as fh:
        chunks = [r for r in StreamReader(fh, emit_chunks=True).records if isinstance(r, Chunk)]

    def walk_ours():  # the part kept: decompress by the library, message heads by struct
        n = 0
        for c in chunks:
            t = index_chunk(scan_mod.chunk_data(c))
            mv = memoryview(t.data)
            for a, b in zip((t.starts + MSG_HEAD_SIZE).tolist(), t.ends.tolist()):
                mv[a:b]
                n += 1
        return n

    def walk_library():  # the library's public alternative: one Message object per record
        n = 0
        for c in chunks:
            for r in breakup_chunk(c, validate_crc=True):
                r.data
                n += 1
        return n

    def library_indexed():
        with path.open("rb") as fh:
            return sum(1 for _ in make_reader(fh).iter_messages())

    out = {}
    for name, fn in (("bench reader (Log.iter_raw)", ours), ("chunks: index_chunk", walk_ours),
                     ("chunks: mcap breakup_chunk", walk_library),
                     ("mcap make_reader().iter_messages", library_indexed)):
        best = None
        for _ in range(repeat):
            c0 = time.process_time()
            n = fn()
            dt = time.process_time() - c0
            best = dt if best is None else min(best, dt)
        out[name] = (best, n)
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "bench.cli", "log", "info", str(path)],
                       capture_output=True, check=True)
        walls.append(time.perf_counter() - t0)
    out["bench log info (process, wall)"] = (min(walls), None)
    return out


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
    print("reading every message of the recorded log (CPU, best of the runs):")
    for name, (sec, n) in reading(tmp / "run.mcap", args.repeat).items():
        per = f" = {sec / n * 1e6:.2f} us per message ({n} messages)" if n else ""
        print(f"  {name:<32} {sec:.3f} s{per}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
