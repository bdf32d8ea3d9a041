"""Safety settings a case file cannot switch off, fault injection that needs a
flag on real ports, and an emulated rig that dies with the bench that spawned it."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import time

import pytest
from hil_helpers import PY, ROOT, process_gone, read_rig_log, wait_for, write_case

from bench.errors import ConfigError
from bench.hil.config import format_bound, safety_bounds
from bench.hil.loops import pd_roll_system
from bench.hil.session import Session, run_session

pytestmark = pytest.mark.timeout(120)


def _bench(*args):
    return subprocess.run([PY, "-m", "bench.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=100)


def _line_of(case, text: str) -> int:
    return next(i for i, line in enumerate(case.read_text().splitlines(), 1) if text in line)


#: settings that once could switch the safety layer off, and what they were set to
DISABLING = [
    ({"imu": {"stale_periods": 1e9}}, "hil.imu.stale_periods", "stale_periods", ">= 1 and <= 10 IMU periods"),
    ({"esc": {"status_timeout_s": 1e12}}, "hil.esc.status_timeout_s", "status_timeout_s",
     ">= 0.05 and <= 1 s"),
    ({"failsafe_s": 1e-9}, "hil.failsafe_s", "failsafe_s", ">= 0.2 and <= 10 s"),
    ({"limits": {"ramp_per_s": 1e9}}, "hil.limits.ramp_per_s", "ramp_per_s", ">= 0.5 and <= 50 M*/s"),
    ({"preflight": {"max_tilt_rad": 3.0}}, "hil.preflight.max_tilt_rad", "max_tilt_rad",
     ">= 0.01 and <= 0.5 rad"),
    ({"preflight": {"gravity_tolerance": 1e9}}, "hil.preflight.gravity_tolerance", "gravity_tolerance",
     ">= 0.01 and <= 0.3 of g"),
    ({"preflight": {"timeout_s": 1e9}}, "hil.preflight.timeout_s", "timeout_s", ">= 0.5 and <= 30 s"),
    ({"imu": {"fusion_rate_hz": 1e-9}}, "hil.imu.fusion_rate_hz", "fusion_rate_hz", ">= 50 and <= 200 Hz"),
    ({"envelope": {"max_roll_rad": 7.0}}, "hil.envelope.max_roll_rad", "max_roll_rad",
     ">= 0.05 and <= 1.05 rad"),
    ({"envelope": {"max_rate_rad_s": 1e9}}, "hil.envelope.max_rate_rad_s", "max_rate_rad_s",
     ">= 0.5 and <= 30 rad/s"),
    ({"can": {"send_timeout_s": 1e9}}, "hil.can.send_timeout_s", "send_timeout_s", ">= 0.001 and <= 0.1 s"),
]


@pytest.mark.parametrize("hil, field, key, expected", DISABLING, ids=[d[1] for d in DISABLING])
def test_a_setting_that_would_switch_a_safety_check_off_is_refused_at_load(tmp_path, hil, field, key,
                                                                           expected):
    case = write_case(tmp_path / "c.yaml", {"rate_hz": 100, "emulated": True, **hil})
    with pytest.raises(ConfigError) as exc:
        Session(case, arm=True, record=False)
    msg = str(exc.value)
    line = _line_of(case, key)
    assert re.search(rf"{re.escape(str(case))}:{line}: {re.escape(field)}: expected a number "
                     rf"{re.escape(expected)}, got ", msg), msg


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
@pytest.mark.parametrize("key", ["stale_periods", "status_timeout_s", "failsafe_s", "ramp_per_s"])
def test_a_non_finite_safety_setting_is_refused_with_its_line(tmp_path, key, value):
    section = {"stale_periods": "imu", "status_timeout_s": "esc", "ramp_per_s": "limits"}.get(key)
    hil = {section: {key: value}} if section else {key: value}
    case = write_case(tmp_path / "c.yaml", {"rate_hz": 100, "emulated": True, **hil})
    with pytest.raises(ConfigError) as exc:
        Session(case, arm=True, record=False)
    expected = f"{case}:{_line_of(case, key)}: expected a finite number, got "
    assert str(exc.value).startswith(expected), exc.value


def test_the_watchdog_off_case_file_is_one_line_and_exit_2(tmp_path):
    case = write_case(tmp_path / "off.yaml", {"rate_hz": 100, "emulated": True,
                                              "imu": {"stale_periods": 1e9}})
    p = _bench("hil", str(case), "--arm")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    line = _line_of(case, "stale_periods")
    assert p.stderr.strip().splitlines() == [
        f"bench: error: {case}:{line}: hil.imu.stale_periods: expected a number >= 1 and <= 10 IMU periods, "
        f"got 1000000000.0"]


def test_a_pre_flight_tilt_outside_the_envelope_is_refused(tmp_path):
    case = write_case(tmp_path / "c.yaml", {"rate_hz": 100, "emulated": True,
                                            "preflight": {"max_tilt_rad": 0.4},
                                            "envelope": {"max_roll_rad": 0.3}})
    with pytest.raises(ConfigError, match=r"preflight.max_tilt_rad 0.4 rad must be below the envelope"):
        Session(case, arm=True, record=False)


def test_every_bounded_setting_is_in_the_readme_bounds_table():
    readme = (ROOT / "README.md").read_text()
    rows = {m.group(1): m.group(0) for m in re.finditer(r"^\| `(hil\.[a-z_.]+)` \|.*$", readme, re.M)}
    for path, default, lo, hi, unit, why in safety_bounds():
        assert path in rows, f"README bounds table has no row for {path}"
        cells = [c.strip() for c in rows[path].strip("|").split("|")]
        assert cells[2] == f"{format_bound(lo)} to {format_bound(hi)} {unit}", (path, cells)
        shown = cells[1].split()[0]
        assert (default is None and shown in ("case's", "vehicle's")) or \
            float(shown) == pytest.approx(default, rel=1e-3), (path, cells)
    assert set(rows) == {r[0] for r in safety_bounds()}  # and nothing the code does not bound


def test_with_the_widest_legal_staleness_a_silent_imu_still_flies_into_the_failsafe(tmp_path):
    rig_log = tmp_path / "rig.jsonl"
    case = write_case(tmp_path / "stale.yaml", {
        "rate_hz": 100, "imu": {"stale_periods": 10},
        "emulated": {"faults": ["imu_silent@1.0"], "log": rig_log.name, "command_delay_s": 0.0}},
        duration_s=4.0)
    out = run_session(case, arm=True, log=lambda m: None,
                      system_factory=lambda b: pd_roll_system(b, rate_hz=100.0))
    assert out.exit_code == 1 and out.reason == "imu_stale", out.detail
    log = read_rig_log(rig_log)
    t_fault = next(e["t"] for e in log if e["event"] == "fault")
    # flown blind for the 10 x 10 ms window, not 3 s: 0.1 s of margin for the loaded host
    last_nonzero = max(e["t"] for e in log if e["event"] == "cmd" and any(e["cmd"]))
    assert last_nonzero - t_fault < 0.1 + 0.1


def test_fault_injection_on_a_real_port_needs_an_explicit_flag(tmp_path):
    master, slave = os.openpty()  # a serial device as far as the rig can tell
    try:
        port = os.ttyname(slave)
        p = _bench("emulate", "rig", "--can", port, "--fault", "can_drop@1", "--duration", "0.2")
        assert p.returncode == 2 and "Traceback" not in p.stderr
        assert f"--fault with a real port (--can {port})" in p.stderr and "--faults-on-device" in p.stderr
        p = _bench("emulate", "rig", "--can", port, "--fault", "can_drop@1", "--faults-on-device",
                   "--duration", "0.2", "--log", str(tmp_path / "r.jsonl"))
        assert p.returncode == 0, p.stderr
        # without faults a real port needs no flag; a port without a file descriptor is one line
        assert _bench("emulate", "rig", "--can", port, "--duration", "0.2").returncode == 0
        p = _bench("emulate", "rig", "--can", "loop://", "--duration", "0.2")
        assert p.returncode == 2 and "loop:// has no file descriptor" in p.stderr
        assert "Traceback" not in p.stderr
    finally:
        os.close(master)
        os.close(slave)


def test_the_emulated_rig_dies_with_a_sigkilled_bench(tmp_path):
    rig_log = tmp_path / "rig.jsonl"
    case = write_case(tmp_path / "kill.yaml", {
        "rate_hz": 100, "emulated": {"log": rig_log.name, "command_delay_s": 0.0}},
        duration_s=30.0, name="hil_kill")
    bench = subprocess.Popen([PY, str(ROOT / "tests" / "hil" / "hil_helpers.py"), str(case), "--arm"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        line = ""
        while "emulated rig pid" not in line:
            line = bench.stderr.readline()
            assert line, "the bench ended before it started the rig"
        rig_pid = int(re.search(r"emulated rig pid (\d+)", line).group(1))
        assert wait_for(lambda: rig_log.exists() and any(
            e["event"] == "cmd" and any(e["cmd"]) for e in read_rig_log(rig_log)), 30), "never flew"
        bench.send_signal(signal.SIGKILL)
        bench.wait(10)
        t_kill = time.monotonic()
        # the rig notices within a 1 ms tick; 2 s is the bound on this loaded, shared machine
        assert wait_for(lambda: process_gone(rig_pid), 2.0), "the emulated rig outlived the bench"
        print(f"rig gone {time.monotonic() - t_kill:.3f} s after the SIGKILL")
    finally:
        if bench.poll() is None:
            bench.kill()
    stop = [e for e in read_rig_log(rig_log) if e["event"] == "rig_stop"]
    assert stop and stop[-1]["reason"] == "parent_gone"


def test_a_standalone_rig_stops_on_sigterm_and_logs_why(tmp_path):
    from hil_helpers import start_rig

    rig, info = start_rig(tmp_path / "r.jsonl")
    assert info["pid"] == rig.pid
    rig.send_signal(signal.SIGTERM)
    assert rig.wait(10) == 0
    os.close(rig.liveness_w)
    stop = [e for e in read_rig_log(tmp_path / "r.jsonl") if e["event"] == "rig_stop"]
    assert stop[-1]["reason"] == "SIGTERM"
