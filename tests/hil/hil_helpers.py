"""Helpers shared by the HIL end-to-end tests (run as a script: a bench session in its own process)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
_VENV_PY = ROOT / ".venv" / "bin" / "python"
PY = str(_VENV_PY) if _VENV_PY.exists() else sys.executable


def write_case(path: Path, hil: dict, *, duration_s: float = 3.0, name: str = "hil_test") -> Path:
    """A minimal case file whose hil: section is ``hil`` (the PD loop replaces its controller)."""
    import yaml

    doc = {"name": name, "axis": "roll", "plant": {"python": "quadrotor"},
           "controller": str(ROOT / "controllers" / "roll_lqg.yaml"),
           "stimulus": {"kind": "step", "amplitude_deg": 10, "time_s": 1.0},
           "duration_s": duration_s, "specs": "roll", "record": path.stem + ".mcap", "hil": hil}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def read_rig_log(path) -> list[dict]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def start_rig(log: Path, *args: str) -> tuple[subprocess.Popen, dict]:
    """``bench emulate rig`` tied to this process by a liveness pipe (it stops if the tests die)."""
    live_r, live_w = os.pipe()
    proc = subprocess.Popen([PY, "-m", "bench.cli", "emulate", "rig", "--log", str(log),
                             "--liveness-fd", str(live_r), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, pass_fds=(live_r,))
    os.close(live_r)
    proc.liveness_w = live_w  # closed with the process (or by the caller)
    info = json.loads(proc.stdout.readline())
    return proc, info


def process_gone(pid: int) -> bool:
    """The process has exited (gone, or a zombie nobody has reaped yet)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


def host_starved(rig_log) -> bool:
    """Whether the emulated rig logged that the host starved it (>= 10 ms late on its 1 ms grid).

    This machine is a shared 2-vCPU VM with CPU steal: a 30 ms IMU watchdog (3 periods at
    100 Hz) can trip because the rig process did not run, not because of a bench bug.
    """
    try:
        return any(e["event"] == "rig_late" and e["by_s"] >= 0.01 for e in read_rig_log(rig_log))
    except FileNotFoundError:
        return False


def retry_if_starved(run, rig_log, is_stale):
    """``run()`` once more when it ended in imu_stale while the host starved the rig (warned)."""
    import warnings

    out = run()
    if is_stale(out) and host_starved(rig_log):
        warnings.warn("imu_stale while the host starved the emulated rig (CPU steal); ran again")
        out = run()
    return out


def wait_for(predicate, timeout_s: float) -> bool:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


if __name__ == "__main__":  # python hil_helpers.py CASE.yaml [--arm]: a PD session in this process
    sys.path.insert(0, str(ROOT))
    from bench.hil.loops import pd_roll_system
    from bench.hil.session import run_session

    case = sys.argv[1]
    out = run_session(case, arm="--arm" in sys.argv,
                      system_factory=lambda b: pd_roll_system(b, rate_hz=100.0))
    print(json.dumps({"exit_code": out.exit_code, "reason": out.reason}))
    sys.exit(out.exit_code)
