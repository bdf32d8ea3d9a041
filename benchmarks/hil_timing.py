"""HIL loop timing: ``python benchmarks/hil_timing.py [--duration 5] [--rates 100 250 1000] [--unrecorded]``.

Prints (never asserts), per loop rate, the **misses by the timing rule** (a period that starts
more than half a period after its deadline, whatever the cause; the first 10 periods apart), the
lateness of the period starts p50 / p99 / max and the worst period, the execution time p99, and
the recording's dropped messages, for

* **pacer only**: the real-time pacer with an empty loop (the floor of this machine), and
* **emulated rig**: a full armed HIL session: the PD roll loop (bench.hil.loops) through the
  HIL bridge, DroneCAN RawCommand over slcan on a pty, the BNO055 read at its 100 Hz fusion
  rate over a pty paced at 115200 baud by the emulated rig in its own process, recording to
  MCAP in the writer process (bench.recording.writer_process), and
* with ``--unrecorded``, **rig, no log**: the same session without the recorder (what the
  recording still costs the loop).

The figures depend on the host's load (printed: the 1-minute load average before and after the
run, and after each row) and on whether SCHED_FIFO was granted (printed).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def pacer_only(rate_hz: float, duration_s: float):
    from bench.hil.realtime import RealtimePacer

    n = int(rate_hz * duration_s)
    p = RealtimePacer(1.0 / rate_hz, max_periods=n + 10)
    p.start()
    try:
        for k in range(n):
            p(k, k / rate_hz)
    finally:
        p.stop()
    return p.stats(rate_hz), {}


def emulated(rate_hz: float, duration_s: float, tmp: Path, record: bool = True):
    import yaml

    from bench.hil.loops import pd_roll_system
    from bench.hil.realtime import TimingStats
    from bench.hil.session import run_session

    case = tmp / f"hil_timing_{int(rate_hz)}.yaml"
    case.write_text(yaml.safe_dump({
        "name": f"hil_timing_{int(rate_hz)}", "axis": "roll", "plant": {"python": "quadrotor"},
        "controller": str(ROOT / "controllers" / "roll_lqg.yaml"),
        "stimulus": {"kind": "step", "amplitude_deg": 10, "time_s": 1.0},
        "duration_s": duration_s, "specs": "roll", "record": f"hil_timing_{int(rate_hz)}.mcap",
        "hil": {"rate_hz": rate_hz, "emulated": {"log": "rig.jsonl", "command_delay_s": 0.0}}}))
    os.environ["BENCH_LOG_DIR"] = str(tmp)  # the session's MCAP and rig log stay in the temp folder
    out = run_session(case, arm=True, log=lambda m: None, record=record,
                      system_factory=lambda b: pd_roll_system(b, rate_hz=rate_hz))
    st = TimingStats(**out.timing)
    return st, {"failsafe": out.reason, "rec_dropped": out.recording.get("dropped"),
                "imu_reads": out.devices.get("imu_samples"), "imu_timeouts": out.devices.get("timeouts")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="seconds per rate")
    ap.add_argument("--rates", type=float, nargs="+", default=[100.0, 250.0, 1000.0])
    ap.add_argument("--rig-only", action="store_true", help="skip the pacer-only rows")
    ap.add_argument("--unrecorded", action="store_true", help="add the rig session without a log")
    args = ap.parse_args(argv)
    rows = []
    notes = set()
    load0 = os.getloadavg()
    loops = [("emulated rig", lambda r, tmp: emulated(r, args.duration, tmp))]
    if args.unrecorded:
        loops.append(("rig, no log", lambda r, tmp: emulated(r, args.duration, tmp, record=False)))
    if not args.rig_only:
        loops.insert(0, ("pacer only", lambda r, tmp: pacer_only(r, args.duration)))
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            for name, fn in loops:
                st, extra = fn(rate, Path(tmp))
                notes.update(st.notes)
                rows.append((name, rate, st, {**extra, "load": f"{os.getloadavg()[0]:.1f}"}))
                time.sleep(0.5)
    print(f"{'loop':13s} {'rate':>5s} {'periods':>7s} {'misses':>13s} {'p50 us':>7s} {'p99 us':>7s} "
          f"{'max us':>8s} {'worst at':>9s} {'exec p99':>8s}  notes")
    for name, rate, st, extra in rows:
        note = ", ".join(f"{k} {v}" for k, v in extra.items() if v is not None)
        misses = f"{st.misses} ({st.miss_pct:.2f}%)"
        print(f"{name:13s} {rate:5.0f} {st.periods:7d} {misses:>13s} {st.lateness_p50_us:7.1f} "
              f"{st.lateness_p99_us:7.1f} {st.lateness_max_us:8.0f} {st.worst_period_t_s:8.2f}s "
              f"{st.exec_p99_us:8.1f}  {note}")
    print(f"miss: a start more than half a period late (first 10 periods apart); "
          f"load average {load0[0]:.1f} before, {os.getloadavg()[0]:.1f} after on {os.cpu_count()} CPUs")
    print("real-time priority: " + ("; ".join(sorted(notes)) if notes else "SCHED_FIFO granted"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
