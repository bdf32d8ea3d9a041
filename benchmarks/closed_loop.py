"""Closed-loop speed: ``python benchmarks/closed_loop.py [CASE] [--repeat 3]``.

roll_lqg at 1 kHz (FMU plant, Kalman filter, LQG, 60 ms delay, sensor noise), in this process:

* unrecorded: real-time factor = simulated s / wall s of the stepping loop (target >= 200x);
* the plant-only floor: the same FMU alone on the master with the same inputs held, and the ratio
  closed loop / floor (target <= 3x);
* fully recorded to MCAP (target >= 30x real time).

Loading, building and FMU instantiation are excluded (``RunResult.wall_s`` times the loop only).
Prints figures; never asserts them.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _built(case_file):
    from bench.cases.build import build_case
    from bench.cases.schema import load_case

    case = load_case(case_file)
    return case, build_case(case, case_file)


def closed_loop(case_file, *, recorded: bool) -> float:
    """Wall time [s] of one run of the case's stepping loop."""
    from bench.cosim.master import Master

    case, built = _built(case_file)
    master = Master(built.system)
    obs = []
    if recorded:
        from bench.recording.recorder import Recorder

        tmp = Path(tempfile.mkdtemp()) / "bench.mcap"
        obs.append(Recorder(tmp))
    res = master.run(case.duration_s, history=False, observers=obs)
    for o in obs:
        o.close()
    return res.wall_s, case.duration_s


def plant_floor(case_file) -> float:
    """Wall time of the plant block alone for the case's duration (inputs at their defaults)."""
    from bench.cosim.master import Master
    from bench.cosim.system import System

    case, built = _built(case_file)
    plant = built.system.blocks["plant"]
    s = System(step_s=case.step_s)
    s.add(plant)
    res = Master(s).run(case.duration_s, history=False)
    return res.wall_s


def measure(case_file=ROOT / "testcases" / "roll_lqg.yaml", repeat: int = 3) -> dict:
    unrec = min(closed_loop(case_file, recorded=False)[0] for _ in range(repeat))
    rec = min(closed_loop(case_file, recorded=True)[0] for _ in range(repeat))
    floor = min(plant_floor(case_file) for _ in range(repeat))
    from bench.cases.schema import load_case

    T = load_case(case_file).duration_s
    return {"case": Path(case_file).stem, "sim_s": T,
            "rtf_unrecorded": T / unrec, "rtf_recorded": T / rec, "rtf_plant_only": T / floor,
            "ratio_to_plant_floor": unrec / floor, "recording_slowdown": rec / unrec}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", default=str(ROOT / "testcases" / "roll_lqg.yaml"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    r = measure(a.case, a.repeat)
    if a.json:
        print(json.dumps(r))
        return
    print(f"{r['case']}: {r['sim_s']:g} s simulated at 1 kHz, best of {a.repeat}")
    print(f"  closed loop, unrecorded : {r['rtf_unrecorded']:8.1f} x real time   (target >= 200)")
    print(f"  plant only (floor)      : {r['rtf_plant_only']:8.1f} x real time")
    print(f"  closed loop / floor     : {r['ratio_to_plant_floor']:8.2f} x         (target <= 3)")
    print(f"  closed loop, recorded   : {r['rtf_recorded']:8.1f} x real time   (target >= 30)")


if __name__ == "__main__":
    main()
