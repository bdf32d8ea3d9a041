"""HIL loop timing: ``python benchmarks/hil_timing.py [--duration 5] [--rates 100 250 1000]``.

Prints (never asserts), per loop rate, the jitter (lateness of each period start after its
absolute deadline) p50 / p99 / max, execution time p99, and overruns (periods that started late
because the previous one ran past their deadline; the first 10 periods are start-up grace), for

* **pacer only**: the real-time pacer with an empty loop (the floor of this machine), and
* **emulated rig**: a full armed HIL session: the PD roll loop (bench.hil.loops) through the
  HIL bridge, DroneCAN RawCommand over slcan on a pty, the BNO055 polled over a pty paced at
  115200 baud by the emulated rig in its own process (at 250 Hz and 1 kHz the IMU data are held
  between its 100 Hz fusion updates), recording to MCAP.

The figures depend on the host's load and on whether SCHED_FIFO was granted (printed).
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


def emulated(rate_hz: float, duration_s: float, tmp: Path):
    import yaml

    from bench.hil.loops import pd_roll_system
    from bench.hil.session import run_session

    case = tmp / f"hil_timing_{int(rate_hz)}.yaml"
    case.write_text(yaml.safe_dump({
        "name": f"hil_timing_{int(rate_hz)}", "axis": "roll", "plant": {"python": "quadrotor"},
        "controller": str(ROOT / "controllers" / "roll_lqg.yaml"),
        "stimulus": {"kind": "step", "amplitude_deg": 10, "time_s": 1.0},
        "duration_s": duration_s, "specs": "roll", "record": f"hil_timing_{int(rate_hz)}.mcap",
        "hil": {"rate_hz": rate_hz, "emulated": {"log": "rig.jsonl", "command_delay_s": 0.0}}}))
    os.environ["BENCH_LOG_DIR"] = str(tmp)  # the session's MCAP and rig log stay in the temp folder
    out = run_session(case, arm=True, log=lambda m: None,
                      system_factory=lambda b: pd_roll_system(b, rate_hz=rate_hz))
    from bench.hil.realtime import TimingStats

    st = TimingStats(**out.timing)
    return st, {"failsafe": out.reason, "imu_samples": out.devices.get("imu_samples"),
                "imu_timeouts": out.devices.get("timeouts"), "esc_status": out.devices.get("esc_status")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="seconds per rate")
    ap.add_argument("--rates", type=float, nargs="+", default=[100.0, 250.0, 1000.0])
    args = ap.parse_args(argv)
    rows = []
    notes = set()
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            for name, fn in (("pacer only", lambda r: pacer_only(r, args.duration)),
                             ("emulated rig", lambda r: emulated(r, args.duration, Path(tmp)))):
                st, extra = fn(rate)
                notes.update(st.notes)
                rows.append((name, rate, st, extra))
                time.sleep(0.5)
    print(f"{'loop':14s} {'rate':>6s} {'periods':>7s} {'p50 us':>8s} {'p99 us':>8s} {'max us':>9s} "
          f"{'exec p99':>9s} {'overruns':>8s}  notes")
    for name, rate, st, extra in rows:
        note = ", ".join(f"{k} {v}" for k, v in extra.items() if v is not None)
        print(f"{name:14s} {rate:6.0f} {st.periods:7d} {st.lateness_p50_us:8.1f} {st.lateness_p99_us:8.1f} "
              f"{st.lateness_max_us:9.1f} {st.exec_p99_us:9.1f} {st.overruns:8d}  {note}")
    print("real-time priority: " + ("; ".join(sorted(notes)) if notes else "SCHED_FIFO granted"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
