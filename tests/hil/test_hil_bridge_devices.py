"""The bridge's command path and watchdog (fake devices), and the emulated devices with the real
host driver over the in-memory serial twin."""

import math
import threading
import time

import numpy as np
import pytest

from bench.cosim.block import StopSimulation
from bench.errors import ConfigError
from bench.hil import bno055 as B
from bench.hil.bridge import MIX, CommandRamp, Envelope, HILBridge
from bench.hil.dronecan_esc import DroneCanCodec, EscStatus, command_value
from bench.hil.emu_devices import EmulatedBno055, EmulatedEsc, Fault
from bench.hil.serial_link import memory_serial_pair


class FakeIO:
    """HilIO's loop-thread interface without devices (the ramp is the real one)."""

    motors = [0, 1, 2, 3]

    def __init__(self, ramp_per_s=1e9):
        self.ramp = CommandRamp(ramp_per_s)
        self.streaming = True
        self.sent = []
        self.sample = B.ImuSample(0.1, 0.0, 0.0, 0.2, 0.0, 0.0, (0.0, 0.0, -9.81), t_ns=time.monotonic_ns())
        self.count = 1
        self.status_age = 0.0
        self.fail_send = False
        self.last_imu_error = None

        class Can:
            last_error = "CanOperationError: gone"

        self.can = Can()

    def latest(self):
        return self.sample, self.count

    def send_m_star(self, target):
        now = time.monotonic_ns()
        m = self.ramp.limit(target, now)
        raw = [command_value(x) for x in m]
        self.sent.append(raw)
        if not self.fail_send:
            self.ramp.sent(m, now)
        return not self.fail_send, raw

    def send_zero(self):
        self.sent.append([0, 0, 0, 0])
        self.ramp.sent(0.0, time.monotonic_ns())
        return True

    def stream_zeros(self, on):
        self.streaming = on

    def align_imu_reads(self, deadline_ns):
        pass

    def oldest_status_age_s(self, escs):
        return self.status_age


def _bridge(io, **kw):
    b = HILBridge("plant", io=io, **kw)
    b.initialize(0.0)
    return b


def test_mixing_sqrt_and_raw_command_eq10():
    io = FakeIO()
    io.send_zero()  # the zero stream's last zero; the ramp (1e9/s) does not bind after it
    time.sleep(0.001)
    b = _bridge(io, armed=True)
    b.u[:] = [0.5, 0.1, 0.0, 0.0]  # f_t, tau_x, tau_y, tau_z
    b.step(0.0, 0.01)
    m = MIX @ np.array([0.5, 0.1, 0.0, 0.0])
    assert m.tolist() == pytest.approx([0.4, 0.5, 0.6, 0.5])  # M1 right slows, M3 left speeds: +roll
    assert io.sent[-1] == [round(8191 * math.sqrt(x)) for x in m]


def test_outputs_come_from_the_imu_sample():
    io = FakeIO()
    b = _bridge(io)
    b.output(0.0)
    assert b.y[b.output_index("phi")] == 0.1 and b.y[b.output_index("p")] == 0.2
    assert b.y[b.output_index("acc_z")] == -9.81


def test_unarmed_sends_only_zeros():
    io = FakeIO()
    b = _bridge(io, armed=False)
    b.u[:] = [0.5, 0.2, 0.0, 0.0]
    for k in range(5):
        b.step(k * 0.01, 0.01)
    assert io.sent and all(c == [0, 0, 0, 0] for c in io.sent)


def test_ramp_and_cap_limit_the_commands():
    io = FakeIO(ramp_per_s=10.0)
    io.send_zero()
    b = _bridge(io, armed=True, max_command=0.6, imu_stale_s=10.0)  # a loaded host may sleep long
    b.u[:] = [1.0, 0.0, 0.0, 0.0]
    for k in range(40):
        time.sleep(0.005)
        b.step(k * 0.01, 0.01)
        io.sample.t_ns = time.monotonic_ns()
        io.count += 1
        b.output(k * 0.01)
    assert not io.streaming  # the loop owns the commands from its first step
    assert io.sent[-1] == [round(8191 * 0.6)] * 4  # capped at max_command
    assert b.m_star.tolist() == pytest.approx([0.6] * 4)


def test_ramp_bounds_each_send_by_the_time_since_the_last_send():
    ramp = CommandRamp(20.0)
    ms = 1_000_000
    assert ramp.limit([1.0] * 4, 0) == [0.0] * 4  # the first command is zero
    ramp.sent(0.0, 0)
    m = ramp.limit([1.0] * 4, 10 * ms)  # one 10 ms period: 0.2
    assert m == pytest.approx([0.2] * 4)
    ramp.sent(m, 10 * ms)
    # a late period: the loop catches up with four sends within 0.3 ms.  A per-call ramp
    # (rate x max(h, elapsed)) would allow 0.2 each, 0.2 -> 1.0; the elapsed time allows 0.006
    t = 10 * ms
    for _ in range(4):
        t += 75_000
        m = ramp.limit([1.0] * 4, t)
        ramp.sent(m, t)
    assert m == pytest.approx([0.2 + 20.0 * 0.0003] * 4)
    # downwards alike, and a gap allows what its length allows
    m = ramp.limit([0.0] * 4, t + 5 * ms)
    assert m == pytest.approx([0.206 - 0.1] * 4)


def test_the_envelope_stops_with_attitude_limit_before_sending():
    io = FakeIO()
    io.send_zero()
    time.sleep(0.001)
    b = _bridge(io, armed=True, envelope=Envelope(max_roll_rad=0.5, max_pitch_rad=0.5, max_rate_rad_s=2.0))
    b.u[:] = [0.5, 0.0, 0.0, 0.0]
    b.step(0.0, 0.01)
    assert any(io.sent[-1])
    for sample, what in ((B.ImuSample(0.6, 0, 0, 0, 0, 0, (0, 0, -9.81)), "|phi| 34.4 deg > 28.6 deg"),
                         (B.ImuSample(0, -0.55, 0, 0, 0, 0, (0, 0, -9.81)), "|theta|"),
                         (B.ImuSample(0, 0, 0, 0, 0, -2.5, (0, 0, -9.81)), "|r| 2.50 rad/s > 2 rad/s")):
        io.sample = sample
        io.sample.t_ns = time.monotonic_ns()
        io.count += 1
        b.output(0.01)
        n = len(io.sent)
        with pytest.raises(StopSimulation, match="attitude_limit"):
            b.step(0.01, 0.01)
        assert b.failsafe_reason == "attitude_limit" and what in b.failsafe_detail
        assert io.sent[n:] == [[0, 0, 0, 0]]  # the period's command was not sent: zero instead
        assert io.streaming  # and the zero stream runs again


@pytest.mark.parametrize("setup, reason", [
    (lambda io, b: setattr(io, "fail_send", True), "can_error"),
    (lambda io, b: setattr(io, "status_age", 0.6), "esc_silent"),
    (lambda io, b: b.u.__setitem__(1, math.nan), "nonfinite_command"),
    (lambda io, b: b.stop_flag.set(), "operator_stop"),
])
def test_watchdog_reasons(setup, reason):
    io = FakeIO()
    b = _bridge(io, armed=True, stop_flag=threading.Event())
    b.u[:] = [0.5, 0.0, 0.0, 0.0]
    b.step(0.0, 0.01)
    setup(io, b)
    with pytest.raises(StopSimulation) as exc:
        b.step(0.01, 0.01)
    assert exc.value.reason == reason == b.failsafe_reason
    assert io.sent[-1] == [0, 0, 0, 0]


def test_imu_stale_after_three_periods():
    io = FakeIO()
    b = _bridge(io, armed=True, imu_stale_s=0.03)
    b.u[:] = [0.5, 0.0, 0.0, 0.0]
    b.output(0.0)
    b.step(0.0, 0.01)
    time.sleep(0.04)  # no new sample for more than 3 periods of 10 ms
    b.output(0.01)
    with pytest.raises(StopSimulation, match="imu_stale"):
        b.step(0.01, 0.01)


def test_bridge_needs_a_session_and_command_ports():
    with pytest.raises(ConfigError, match="HIL session"):
        HILBridge("plant")
    from bench.cosim.block import Port

    with pytest.raises(ConfigError, match="tau_x_cmd"):
        HILBridge("plant", io=FakeIO(), inputs=(Port("f_t_cmd"),))


# -- emulated devices -------------------------------------------------------------------------
def test_emulated_esc_answers_and_times_out():
    esc = EmulatedEsc(4, timeout_s=0.1)
    bench = DroneCanCodec(node_id=100)
    for can_id, data in bench.raw_command([0, 4096, 8191, 100]):
        esc.on_frame(can_id, data, now=1.0)
    assert esc.m_cmd() == pytest.approx([0.0, (4096 / 8191) ** 2, 1.0, (100 / 8191) ** 2])
    statuses = [bench.feed(i, d) for i, d in esc.due_frames(1.0)]
    got = [s for s in statuses if isinstance(s, EscStatus)]
    assert sorted(s.esc_index for s in got) == [0, 1, 2, 3] and {s.node_id for s in got} == {20, 21, 22, 23}
    esc.check_timeout(1.09)
    assert esc.m_cmd()[2] == 1.0
    esc.check_timeout(1.11)
    assert esc.m_cmd() == [0.0] * 4 and esc.timed_out


def test_fault_parsing():
    assert Fault.parse("latency@2:0.05") == Fault("latency", 2.0, "0.05")
    with pytest.raises(ConfigError, match="expected one of"):
        Fault.parse("gremlins@1")
    with pytest.raises(ConfigError, match="garbage mode"):
        Fault.parse("garbage@1:loud")


class DeviceThread:
    """The emulated BNO055 behind the device end of a memory serial pair."""

    def __init__(self, dev_link, imu: EmulatedBno055):
        self.dev, self.imu = dev_link, imu
        self.stop = threading.Event()
        self.t = threading.Thread(target=self.run, daemon=True)
        self.t.start()

    def run(self):
        while not self.stop.is_set():
            data = self.dev.read(max(1, self.dev.in_waiting))
            now = time.monotonic()
            self.imu.update(now, dict(phi=0.2, theta=-0.1, psi=-3.0, p=0.5, q=0.0, r=-0.25,
                                      acc_x=0.0, acc_y=1.0, acc_z=-9.7))
            for req in self.imu.parser.feed(data):
                self.dev.write(self.imu.handle(req, now))


def test_host_driver_configures_ndof_retries_overrun_and_reads_body_frame():
    host, dev = memory_serial_pair(timeout=0.002)
    imu = EmulatedBno055()
    th = DeviceThread(dev, imu)
    try:
        drv = B.Bno055(host, overrun_wait_s=0.004)
        drv.configure(settle=False)  # no datasheet waits: the first reads hit the busy fusion MCU
        assert imu.mode == B.MODE_NDOF and imu.regs[B.UNIT_SEL] == B.UNIT_SEL_SI
        s = drv.read_sample()
        assert drv.overruns >= 1  # EE 07 after the mode change was retried, not fatal
        assert s.phi == pytest.approx(0.2, abs=2e-3) and s.theta == pytest.approx(-0.1, abs=2e-3)
        assert s.psi == pytest.approx(-3.0, abs=2e-3) and s.r == pytest.approx(-0.25, abs=2e-3)
        assert s.acc == pytest.approx((0.0, 1.0, -9.7), abs=0.01)
        # writes to read-only registers are refused with a status, reported as one line
        with pytest.raises(Exception, match="write 0x1A: expected EE 01"):
            drv.write(B.EUL_DATA, b"\x00")
    finally:
        th.stop.set()
        th.t.join(1)


def test_host_driver_times_out_on_a_silent_device():
    host, _dev = memory_serial_pair(timeout=0.001)
    drv = B.Bno055(host, timeout_s=0.005, retries=2)
    with pytest.raises(Exception, match="no response"):
        drv.read(B.CHIP_ID, 1)
    assert drv.timeouts == 2


def test_hil_io_with_a_dbc_esc_over_the_memory_can_twin():
    from bench.hil.bridge import HilIO
    from bench.hil.can_link import CanLink
    from bench.hil.dbc_esc import DbcEscCodec

    class FakeImu:
        def read_sample(self):
            time.sleep(0.002)
            return B.ImuSample(0, 0, 0, 0, 0, 0, (0, 0, -9.81), t_ns=time.monotonic_ns())

        def stats(self):
            return {}

    bench_end, esc_end = CanLink.memory_pair()
    io = HilIO(bench_end, DbcEscCodec(), FakeImu(), motors=[0, 1, 2, 3], ramp_per_s=50.0)
    io.start()
    try:
        io.send_zero()
        assert esc_end.recv(1.0).data == bytes(8)
        time.sleep(0.2)  # the ramp allows 50/s x 0.2 s: every command below is reached at once
        ok, raw = io.send_m_star([100 / 8191, 200 / 8191, 300 / 8191, 1.0])
        assert ok and raw == [100, 200, 300, 8191]
        msg = esc_end.recv(1.0)
        assert msg.arbitration_id == 0x100 and msg.is_extended_id
        assert bytes(msg.data) == bytes.fromhex("6400c8002c01ff1f")
        esc = DbcEscCodec()
        for i in range(4):
            [(can_id, data)] = esc.esc_status(esc_index=i, rpm=1000 * i)
            esc_end.send(can_id, data)
        t_end = time.monotonic() + 2
        while io.esc_heard() != {0, 1, 2, 3} and time.monotonic() < t_end:
            time.sleep(0.01)
        assert io.esc_heard() == {0, 1, 2, 3} and io.status[3].rpm == 3000
        assert io.oldest_status_age_s([0, 1, 2, 3]) < 1.0 and io.latest()[1] > 0
    finally:
        io.stop()
        bench_end.close()
        esc_end.close()
