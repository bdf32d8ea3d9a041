"""`bench hil` / `bench emulate` command-line behaviour: motor test, bad input, help, the rig's JSON line."""

from __future__ import annotations

import json
import subprocess

import pytest
from hil_helpers import PY, ROOT, read_rig_log, write_case

pytestmark = pytest.mark.timeout(120)


def _bench(*args, **kw):
    return subprocess.run([PY, "-m", "bench.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=100, **kw)


def test_motor_test_spins_only_the_named_motor_at_the_low_command(tmp_path):
    case = write_case(tmp_path / "mt.yaml", {"rate_hz": 100, "emulated": {"log": "rig.jsonl"},
                                             "esc": {"motors": [3, 2, 1, 0]},  # M1 on index 3 ...
                                             "motor_test": {"command": 0.12, "duration_s": 1.0}})
    p = _bench("hil", "motor-test", str(case), "--arm", "--motor", "2", "--json")
    out = json.loads(p.stdout)
    assert p.returncode == 0 and out["reason"] is None, (out["exit_code"], out["detail"], p.stderr)
    cmds = [e["cmd"] for e in read_rig_log(tmp_path / "rig.jsonl") if e["event"] == "cmd"]
    spinning = [c for c in cmds if any(c)]
    assert spinning and all(c[0] == c[1] == c[3] == 0 for c in spinning)  # M2 is RawCommand index 2
    assert max(c[2] for c in spinning) == round(8191 * 0.12) and not any(cmds[-1])


def test_motor_test_needs_arm_and_a_valid_motor(tmp_path):
    case = write_case(tmp_path / "mt.yaml", {"rate_hz": 100, "emulated": True})
    p = _bench("hil", "motor-test", str(case), "--motor", "2")
    assert p.returncode == 2 and "needs --arm" in p.stderr and "Traceback" not in p.stderr
    p = _bench("hil", "motor-test", str(case), "--arm", "--motor", "5")
    assert p.returncode == 2 and "--motor: expected 1..4, got 5" in p.stderr


def test_bad_hil_section_reports_every_problem_with_its_line(tmp_path):
    case = write_case(tmp_path / "bad.yaml", {"rate_hz": 100, "emulatd": True,
                                              "esc": {"motors": [0, 1, 1, 3]},
                                              "imu": {"baud": -1}})
    p = _bench("hil", str(case))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "unknown key 'hil.emulatd' (did you mean 'emulated'?)" in p.stderr
    assert "esc.motors" in p.stderr and "imu.baud" in p.stderr
    assert f"{case}:" in p.stderr  # file:line on each problem


def test_real_devices_need_their_paths(tmp_path):
    case = write_case(tmp_path / "real.yaml", {"rate_hz": 100})
    p = _bench("hil", str(case))
    assert p.returncode == 2 and "can.channel and imu.port" in p.stderr


def test_missing_device_is_one_line(tmp_path):
    case = write_case(tmp_path / "gone.yaml", {"rate_hz": 100,
                                               "can": {"interface": "slcan", "channel": "/dev/nonexistent"},
                                               "imu": {"port": "/dev/nonexistent2"}})
    p = _bench("hil", str(case))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "CAN slcan /dev/nonexistent: cannot open" in p.stderr


def test_emulate_rig_prints_its_devices_as_one_json_line(tmp_path):
    p = _bench("emulate", "rig", "--duration", "0.5", "--fault", "imu_silent@1",
               "--log", str(tmp_path / "r.jsonl"))
    assert p.returncode == 0
    lines = p.stdout.splitlines()
    assert len(lines) == 1
    info = json.loads(lines[0])
    assert info["can"]["interface"] == "slcan" and info["can"]["channel"].startswith("/dev/")
    assert info["serial"].startswith("/dev/") and info["faults"] == ["imu_silent@1"]
    assert info["command_delay_s"] == pytest.approx(0.06 - 0.005 - 30 * 10 / 115200)
    p = _bench("emulate", "rig", "--fault", "gremlins@1", "--duration", "0.1")
    assert p.returncode == 2 and "expected one of" in p.stderr


def test_log_dir_puts_the_session_and_rig_logs_there(tmp_path):
    """`--log-dir` wins over $BENCH_LOG_DIR (here tmp_path), as for `bench run`."""
    case = write_case(tmp_path / "dry.yaml", {"rate_hz": 100, "emulated": True})
    for folder, args in (("session", ["hil", str(case), "--duration", "1"]),
                         ("motor", ["hil", "motor-test", str(case), "--arm", "--motor", "1"])):
        logs = tmp_path / folder
        p = _bench(*args, "--log-dir", str(logs))
        assert p.returncode == 0, p.stderr
        written = {f.name for f in logs.iterdir()}
        assert "dry_rig.jsonl" in written and any(n.endswith(".mcap") for n in written), written
    assert not list(tmp_path.glob("*.mcap")) and not list(tmp_path.glob("*.jsonl"))
