"""End-to-end HIL sessions against the emulated rig in a separate process (slcan and BNO055 over
ptys): a flight, no --arm, every watchdog reason from its injected fault, SIGKILL of the bench.

The loop is the small PD roll loop of :mod:`bench.hil.loops` (the machinery under test is the
same the case runner uses: bridge, pacer, pre-flight, watchdog, failsafe, recording).
"""

from __future__ import annotations

import base64
import math
import os
import re
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
from hil_helpers import (
    PY,
    ROOT,
    host_starved,
    read_rig_log,
    retry_if_starved,
    start_rig,
    wait_for,
    write_case,
)

from bench.hil.dronecan_esc import DroneCanCodec, RawCommandMsg
from bench.hil.loops import pd_roll_system
from bench.hil.session import run_session
from bench.recording.reader import Log

pytestmark = pytest.mark.timeout(120)


def _session(tmp_path, *, faults=(), arm=True, duration_s=3.0, factory=None, name="hil_test", **hil):
    case = write_case(tmp_path / f"{name}.yaml",
                      {"rate_hz": 100, "emulated": {"faults": list(faults), "log": "rig.jsonl",
                                                    "command_delay_s": 0.0}, **hil},
                      duration_s=duration_s, name=name)
    keep = []

    def run():
        keep.clear()
        return run_session(case, arm=arm, keep=keep, log=lambda m: None,
                           system_factory=factory or (lambda b: pd_roll_system(b, rate_hz=100.0)))

    if any(f.startswith(("imu_", "garbage", "latency")) for f in faults):
        out = run()  # the fault under test is itself an IMU failure: no second chance
    else:
        out = retry_if_starved(run, tmp_path / "rig.jsonl", lambda o: o.reason == "imu_stale")
    return out, keep[0], read_rig_log(tmp_path / "rig.jsonl")


def _commands(rig_log):
    return [e for e in rig_log if e["event"] == "cmd"]


def _assert_zero_after_failsafe(rig_log):
    """After the injected fault: non-zero commands, then only zeros (or silence and the ESC timeout)."""
    i_fault = next(i for i, e in enumerate(rig_log) if e["event"] == "fault")
    after = [e for e in rig_log[i_fault:] if e["event"] in ("cmd", "esc_timeout")]
    seen_zero = False
    for e in after:
        if e["event"] == "esc_timeout" or not any(e["cmd"]):
            seen_zero = True
        elif seen_zero:
            raise AssertionError(f"non-zero command after the failsafe zeroed the ESC: {e}")
    assert seen_zero, "the ESC never saw a zero command nor timed out after the fault"


def test_armed_session_flies_the_step_and_records(tmp_path):
    out, s, rig = _session(tmp_path, duration_s=3.0)
    assert out.exit_code == 0 and out.reason is None
    assert out.preflight["passed"] and out.preflight["esc_heard"] == [0, 1, 2, 3]
    phi = s.run_result["plant.phi"]
    t = s.run_result.time
    ref = math.radians(10)
    assert abs(np.mean(phi[t > 2.5]) - ref) < 0.05 * ref  # the rig followed the 10 deg step
    assert np.max(np.abs(phi[t < 0.9])) < 0.01  # and nothing before it
    # the emulated ESC saw the session: non-zero during the flight, zero at the end
    cmds = _commands(rig)
    assert any(any(c["cmd"]) for c in cmds) and not any(cmds[-1]["cmd"])
    # MCAP: pre-flight event before the first non-zero command frame; timing; raw frames both ways
    log = Log(out.record)
    events = log.events()
    kinds = [e["kind"] for e in events]
    assert kinds.index("preflight") < kinds.index("armed") < kinds.index("first_nonzero_command")
    lt_events, ev_msgs = log.messages("/bench/events")
    t_pre = lt_events[[e["kind"] for e in ev_msgs].index("preflight")]
    lt_can, can_msgs = log.messages("/hil/can")
    codec = DroneCanCodec()
    first_nonzero = None
    for lt, m in zip(lt_can, can_msgs):
        if m["dir"] == "tx":
            msg = codec.feed(m["id"], base64.b64decode(m["data"]))
            if isinstance(msg, RawCommandMsg) and any(msg.cmd):
                first_nonzero = lt
                break
    assert first_nonzero is not None and t_pre < first_nonzero
    assert {m["dir"] for m in can_msgs} == {"tx", "rx"}
    assert "/hil/serial" in log.channels and "/plant/attitude" in log.channels
    _, timing = log.messages("/hil/timing")
    assert timing[-1]["periods"] == out.timing["periods"] >= 290
    assert {"lateness_p99_us", "misses", "worst_period", "lateness_max_us"} <= set(timing[-1])
    _, periods = log.messages("/hil/timing/period")
    assert len(periods) == out.timing["periods"]
    assert [e["kind"] for e in events][-1] == "session_end"


def test_without_arm_the_esc_never_sees_a_non_zero_command(tmp_path):
    out, s, rig = _session(tmp_path, arm=False, duration_s=2.0)
    assert out.exit_code == 0 and out.preflight["passed"] and not s.bridge.armed
    cmds = _commands(rig)
    assert len(cmds) >= 1 and not any(any(c["cmd"]) for c in cmds)
    stop = [e for e in rig if e["event"] == "rig_stop"][-1]
    assert stop["commands"] > 100 and stop["nonzero_commands"] == 0


@pytest.mark.parametrize("fault, reason", [
    ("imu_silent@0.5", "imu_stale"),
    ("garbage@0.5", "imu_stale"),
    ("latency@0.5:0.08", "imu_stale"),
    ("can_drop@0.5", "esc_silent"),
    ("esc_status_stop@0.5", "esc_silent"),
    ("can_close@0.5", "can_error"),
])
def test_each_injected_fault_triggers_its_failsafe(tmp_path, fault, reason):
    out, s, rig = _session(tmp_path, faults=[fault], duration_s=4.0)
    assert out.exit_code == 1
    assert out.reason == reason, out.detail
    assert any(e["event"] == "fault" for e in rig)
    _assert_zero_after_failsafe(rig)
    events = Log(out.record).events()
    fs = [e for e in events if e["kind"] == "failsafe"]
    assert len(fs) == 1 and fs[0]["reason"] == reason and fs[0]["zero_for_s"] == 0.5


def test_garbage_before_responses_is_survived(tmp_path):
    # random bytes ahead of every BNO055 response: the parser resynchronises, no failsafe
    out, s, rig = _session(tmp_path, faults=["garbage@0.3:prefix"], duration_s=2.0)
    assert out.reason is None and out.exit_code == 0
    assert out.devices["parse_errors"] > 10


class _NanAfter:
    """tau_x_cmd becomes NaN at ``t_nan`` (a controller blowing up)."""

    def __new__(cls, t_nan):
        from bench.cosim.block import Block, ports

        class NanAfter(Block):
            inputs = ports(("u", "*"))
            outputs = ports(("y", "*"))
            feedthrough = True

            def output(self, t):
                self.y[0] = math.nan if t >= t_nan else self.u[0]

            def step(self, t, h):
                pass

        return NanAfter("nan")


def test_nonfinite_controller_output_triggers_nonfinite_command(tmp_path):
    def factory(bridge):
        s = pd_roll_system(bridge, rate_hz=100.0)
        s.connections = [c for c in s.connections if c.dst != "plant.tau_x_cmd"]
        s.add(_NanAfter(1.5))
        s.connect("tau.y", "nan.u")
        s.connect("nan.y", "plant.tau_x_cmd")
        return s

    out, s, rig = _session(tmp_path, factory=factory, duration_s=3.0)
    assert out.exit_code == 1 and out.reason == "nonfinite_command"
    cmds = _commands(rig)
    assert any(any(c["cmd"]) for c in cmds) and not any(cmds[-1]["cmd"])


def test_sigterm_is_an_operator_stop_with_a_clean_log(tmp_path):
    rig_log = tmp_path / "rig.jsonl"
    done = threading.Event()

    def flying_now() -> bool:
        # the motors spin in the rig's current run: the log is appended to, and a run that a
        # starved host ended in imu_stale is retried (hil_helpers.retry_if_starved)
        events = read_rig_log(rig_log) if rig_log.exists() else []
        last_stop = max((i for i, e in enumerate(events) if e["event"] == "rig_stop"), default=-1)
        return any(e["event"] == "cmd" and any(e["cmd"]) for e in events[last_stop + 1:])

    def terminate_once_flying():
        # SIGTERM only while the session's handler is installed and the motors spin
        t_end = time.monotonic() + 60
        while not done.is_set() and time.monotonic() < t_end:
            if flying_now():
                time.sleep(0.5)
                if flying_now() and not done.is_set() and \
                        signal.getsignal(signal.SIGTERM) not in (signal.SIG_DFL, None):
                    os.kill(os.getpid(), signal.SIGTERM)
                    return
            time.sleep(0.05)

    killer = threading.Thread(target=terminate_once_flying, daemon=True)
    killer.start()
    try:
        out, s, rig = _session(tmp_path, duration_s=8.0)
    finally:
        done.set()
        killer.join(5)
    assert out.exit_code == 1 and out.reason == "operator_stop"
    log = Log(out.record)
    assert log.complete  # closed cleanly: summary written
    assert [e["kind"] for e in log.events()][-1] == "failsafe"
    cmds = _commands(rig)
    assert not any(cmds[-1]["cmd"])


def test_sigkill_of_the_bench_stops_the_emulated_motor_within_its_timeout(tmp_path):
    rig_log = tmp_path / "rig.jsonl"
    rig, info = start_rig(rig_log)
    try:
        case = write_case(tmp_path / "kill.yaml", {
            "rate_hz": 100, "can": {"interface": "slcan", "channel": info["can"]["channel"]},
            "imu": {"port": info["serial"]}}, duration_s=20.0, name="hil_kill")
        bench = subprocess.Popen([PY, str(ROOT / "tests" / "hil" / "hil_helpers.py"), str(case), "--arm"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
        spinning = wait_for(lambda: rig_log.exists() and sum(
            1 for e in read_rig_log(rig_log) if e["event"] == "cmd" and any(e["cmd"])) > 50, 30)
        assert spinning, "the bench never spun the motors"
        bench.send_signal(signal.SIGKILL)
        bench.wait()
        assert wait_for(lambda: any(e["event"] == "esc_timeout" and any(e["stopped"])
                                    for e in read_rig_log(rig_log)), 5)
    finally:
        rig.terminate()
        rig.wait(5)
    log = read_rig_log(rig_log)
    last_spin = max(i for i, e in enumerate(log) if e["event"] == "cmd" and any(e["cmd"]))
    # the first timeout after the last non-zero command: the motors were spinning when it fired
    timeout = next(e for e in log[last_spin:] if e["event"] == "esc_timeout")
    assert any(timeout["stopped"])
    # the rig checks its 100 ms timeout every 1 ms plant tick; beyond 0.2 s only if the host starved it
    assert timeout["after_s"] >= 0.1
    assert timeout["after_s"] <= 0.2 or host_starved(rig_log), timeout
    cmds_after = [e for e in log if e["event"] == "cmd" and e["t"] > timeout["t"]]
    assert not cmds_after


@pytest.mark.parametrize("fault, problem", [("imu_silent@start", "IMU: BNO055 on "),
                                            ("esc_status_stop@start",
                                             "ESC: no Status from ESC index [0, 1, 2, 3]")])
def test_failed_preflight_never_arms(tmp_path, fault, problem):
    from bench.errors import HardwareError

    case = write_case(tmp_path / "pf.yaml", {"rate_hz": 100, "preflight": {"timeout_s": 1.0},
                                             "emulated": {"faults": [fault], "log": "rig.jsonl"}})
    with pytest.raises(HardwareError, match="pre-flight failed: " + re.escape(problem)):
        run_session(case, arm=True, log=lambda m: None,
                    system_factory=lambda b: pd_roll_system(b, rate_hz=100.0))
    rig = read_rig_log(tmp_path / "rig.jsonl")
    cmds = _commands(rig)
    assert cmds and not any(any(c["cmd"]) for c in cmds)  # zeros only: the bench talked, never armed
    events = Log(tmp_path / "pf.mcap").events()
    pf = next(e for e in events if e["kind"] == "preflight")
    assert pf["passed"] is False and any(problem in p for p in pf["problems"])
    assert "first_nonzero_command" not in [e["kind"] for e in events]


def test_a_chip_turned_90_deg_is_mapped_and_the_emulated_chip_mounted_alike(tmp_path):
    mapping = {"axes": [[0, 1, 0], [1, 0, 0], [0, 0, -1]], "euler": ["roll", "pitch", "heading"]}
    out, s, rig = _session(tmp_path, duration_s=2.5, imu={"mapping": mapping})
    assert out.exit_code == 0 and out.reason is None, out.detail
    phi, t = s.run_result["plant.phi"], s.run_result.time
    assert abs(np.mean(phi[t > 2.2]) - math.radians(10)) < 0.1 * math.radians(10)
    # on the wire the tilt really arrived in the chip's roll register (0x1C), not its pitch
    log = Log(out.record)
    _, ser = log.messages("/hil/serial")
    import struct

    bursts = [base64.b64decode(m["data"]) for m in ser if m["dir"] == "rx"]
    last = next(b for b in reversed(bursts) if len(b) == 26 and b[0] == 0xBB)
    heading, roll, pitch = struct.unpack("<3h", last[2 + 18:2 + 24])
    assert abs(roll / 900 - math.radians(10)) < 0.03 and abs(pitch / 900) < 0.03
