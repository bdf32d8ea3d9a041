"""Motion safety against the emulated rig in its own process (slcan and BNO055 over real
pty byte streams): the ramp holds across a late period, the ESCs never time out between arming
and the end of the session, a rig driven past the envelope ends in ``attitude_limit``, and the IMU
is read at its fusion rate."""

from __future__ import annotations

import base64
import math
import time

import numpy as np
import pytest
from hil_helpers import read_rig_log, retry_if_starved, write_case

from bench.cosim.block import Block, ports
from bench.hil.dronecan_esc import DroneCanCodec, RawCommandMsg
from bench.hil.loops import pd_roll_system
from bench.hil.session import run_session
from bench.recording.reader import Log

pytestmark = pytest.mark.timeout(150)


def _run(tmp_path, hil=None, *, factory=None, duration_s=3.0, name="hil_motion"):
    rig_log = tmp_path / "rig.jsonl"
    case = write_case(tmp_path / f"{name}.yaml", {
        "rate_hz": 100, "emulated": {"log": rig_log.name, "command_delay_s": 0.0}, **(hil or {})},
        duration_s=duration_s, name=name)
    keep = []

    def run():
        keep.clear()
        return run_session(case, arm=True, keep=keep, log=lambda m: None, system_factory=factory)

    # on this shared machine other jobs can starve the rig process (it logs that): once more then
    out = retry_if_starved(run, rig_log, lambda o: o.reason in ("imu_stale", "can_error"))
    return out, keep[0], read_rig_log(rig_log)


def _sent_commands(record) -> tuple[np.ndarray, np.ndarray]:
    """(send time [s], RawCommand values) of every command on the wire, from the MCAP's raw frames."""
    _, msgs = Log(record).messages("/hil/can")
    codec = DroneCanCodec()
    times, cmds = [], []
    for m in msgs:
        if m["dir"] == "tx":
            got = codec.feed(m["id"], base64.b64decode(m["data"]))
            if isinstance(got, RawCommandMsg):
                times.append(m["t_ns"] * 1e-9)  # the bench's monotonic clock when it was sent
                cmds.append(got.cmd[:4])
    return np.asarray(times, dtype=float), np.asarray(cmds, dtype=float)


class _Stall(Block):
    """Holds the loop thread for ``stall_s`` once, at ``t_s``: a late period (a host hiccup)."""

    inputs = ports()
    outputs = ports()

    def __init__(self, name, t_s, stall_s):
        super().__init__(name)
        self.t_s, self.stall_s, self.done = t_s, stall_s, False

    def step(self, t, h):
        if t >= self.t_s and not self.done:
            self.done = True
            time.sleep(self.stall_s)


def test_a_late_period_never_lets_the_ramp_jump_and_is_counted_as_a_miss(tmp_path):
    ramp = 1.0  # M*/s: hover (~0.5) is reached in ~0.5 s, the stall at 0.3 s falls inside the ramp-up

    def factory(bridge):
        s = pd_roll_system(bridge, rate_hz=100.0)
        s.add(_Stall("stall", 0.3, 0.045))
        return s

    out, s, rig = _run(tmp_path, {"limits": {"ramp_per_s": ramp}}, factory=factory, duration_s=1.5)
    assert out.reason is None, out.detail
    # the planted stall: the next period starts >= 35 ms late, a miss (and the periods the loop
    # catches up with while more than half a period late); the summary names the worst period
    t = out.timing
    assert t["misses"] >= 1 and t["lateness_max_us"] >= 35_000 and t["worst_period"] >= 30
    _, periods = Log(out.record).messages("/hil/timing/period")
    worst = periods[t["worst_period"]]
    assert worst["missed"] and worst["lateness_us"] == pytest.approx(t["lateness_max_us"])
    assert any("misses" in n for n in out.notes)
    t, cmd = _sent_commands(out.record)
    rises = np.diff(cmd, axis=0).max(axis=1)
    dt = np.diff(t)
    # each rise bounded by ramp x the time since the previous send (stamped when the send
    # returned; one count for rounding); a per-call ramp rose by 164 counts per catch-up
    # period, sent back to back within a fraction of a millisecond
    allowed = 8191 * ramp * dt + 1
    worst = np.argmax(rises - allowed)
    assert np.all(rises <= allowed), (rises[worst], allowed[worst], dt[worst])
    assert cmd.max() > 3000  # and it did ramp up to hover


def test_no_esc_command_timeout_from_arming_to_the_end_of_the_session(tmp_path):
    # the case's own controller through the case runner, after a pre-flight of 100 IMU samples
    # (1 s): from the link opening to the loop's first step the zero stream keeps the ESCs fed
    out, s, rig = _run(tmp_path, {"preflight": {"imu_samples": 100}}, duration_s=3.0, name="hil_armed_idle")
    assert out.preflight["passed"] and out.reason is None, out.detail
    kinds = [e["event"] for e in rig]
    first_cmd = kinds.index("cmd")
    # the session ends when the bench closes the channel (or the rig sees the bench go)
    end = next(i for i in range(first_cmd, len(kinds)) if kinds[i] in ("slcan_close", "rig_stop"))
    timeouts = [e for e in rig[first_cmd:end] if e["event"] == "esc_timeout"]
    assert not timeouts, timeouts
    cmds = [e for e in rig if e["event"] == "cmd"]
    assert not any(cmds[0]["cmd"])  # zeros first
    first_nonzero = next(i for i, e in enumerate(cmds) if any(e["cmd"]))
    assert first_nonzero > 0 and not any(cmds[first_nonzero - 1]["cmd"])
    assert out.devices["zero_stream_sends"] > 10  # the stream, not the loop, fed the ESCs meanwhile
    # on the wire, from the pre-flight to the end: never a gap near the ESC's 100 ms timeout
    t, _ = _sent_commands(out.record)
    assert np.diff(t).max() < 0.05


def test_a_rig_driven_past_the_envelope_ends_in_attitude_limit(tmp_path):
    # a miswired rig: the roll feedback has the wrong sign, the rig runs away from the reference
    out, s, rig = _run(tmp_path, factory=lambda b: pd_roll_system(b, rate_hz=100.0, kp=-0.25),
                       duration_s=6.0, name="hil_envelope")
    assert out.exit_code == 1 and out.reason == "attitude_limit", (out.reason, out.detail)
    assert "|phi|" in out.detail and "> 45.0 deg" in out.detail
    phi = s.run_result["plant.phi"]
    assert math.radians(45) < np.abs(phi).max() < math.radians(60)  # stopped just past the limit
    cmds = [e["cmd"] for e in rig if e["event"] == "cmd"]
    last_nonzero = max(i for i, c in enumerate(cmds) if any(c))
    assert all(not any(c) for c in cmds[last_nonzero + 1:]) and not any(cmds[-1])
    fs = [e for e in Log(out.record).events() if e["kind"] == "failsafe"]
    assert fs[-1]["reason"] == "attitude_limit"


def test_the_imu_is_read_at_its_fusion_rate_not_polled(tmp_path):
    out, s, rig = _run(tmp_path, {"rate_hz": 250}, factory=lambda b: pd_roll_system(b, rate_hz=250.0),
                       duration_s=2.0, name="hil_imu_rate")
    assert out.reason is None, out.detail
    _, ser = Log(out.record).messages("/hil/serial")
    reads = [m["t_ns"] for m in ser if m["dir"] == "tx" and base64.b64decode(m["data"])[:2] == b"\xaa\x01"]
    span = (reads[-1] - reads[0]) * 1e-9
    # the requests that were not a retry (a timeout or an EE 07 is asked again at once)
    retries = out.devices["timeouts"] + out.devices["overruns"]
    rate = (len(reads) - 1 - retries) / span
    assert 85 <= rate <= 105, (rate, retries)  # ~100 reads a second for 100 Hz of fusion (was ~265)
    assert out.devices["imu_read_hz"] == 100.0
