"""The HIL bridge: a block with the plant's ports, commands out over CAN, outputs in from the IMU.

Registry kind ``hil_bridge``.  A HIL session builds the case's system with the plant replaced by
:class:`HILBridge` (same port names, so every connection of the case still fits) and paces the
master at the loop rate::

    io = HilIO(can_link, DroneCanCodec(), Bno055(serial_link), rate_hz=100, ramp_per_s=20)
    io.start_zero_stream()          # zero commands at the loop rate from now on
    io.start()                      # the I/O thread
    bridge = HILBridge("plant", io=io, armed=True, envelope=Envelope())
    Master(system_with(bridge)).run(10.0, pacer=RealtimePacer(0.01))

* :class:`HilIO` owns the devices.  Its I/O thread reads the BNO055 once per fusion output
  (100 Hz, timed to finish just before a loop deadline), drains received CAN frames (ESC
  Status, NodeStatus) and sends the bench's NodeStatus at 1 Hz.  Its zero stream sends zero
  commands at the loop rate whenever the loop does not own the commands (from opening the
  devices, through the pre-flight and the building of the case's system, until the loop's first
  step, and again after its last), so no ESC's command timeout fires while the bench is armed.
  Every command goes through one :class:`CommandRamp`.
* :class:`HILBridge` is the block.  ``output`` copies the latest IMU sample into the plant's
  output ports (phi, theta, psi, p, q, r, acc_x..z; other plant outputs are held at 0, the
  ``sat_i`` flags report the bridge's own clamping).  ``step`` mixes the normalised commands to
  the four motors (eq. 10), clamps each M_cmd to [0, 1], takes M* = sqrt(M_cmd) (eq. 7-8),
  caps it, sends it through the ramp when armed (zero otherwise), and runs the watchdog: it
  raises :class:`~bench.cosim.block.StopSimulation` with exactly one of :data:`REASONS`.

Decisions
---------
* The ramp bounds the change between two consecutive *sends* by ``ramp_per_s`` times the time
  that elapsed between them on the monotonic clock, whoever sends (loop, zero stream, motor
  test): a loop that catches up after a late period sends several commands within a fraction
  of a millisecond, and a per-call ramp would let the motors jump (0 -> 0.6 in 0.3 ms).
* A zero command is never ramped: cutting the motors is the safe direction on a rig, and the
  failsafe must not keep them spinning for the length of a ramp.
* The IMU is read at the rate the sensor delivers new data (BNO055 fusion output: 100 Hz,
  datasheet BST-BNO055-DS000), not polled back to back: a faster poll returns the same registers
  again (at 1 kHz loops the data are held between updates anyway), keeps the UART busy
  (~265 transactions a second) and costs the I/O thread GIL time the loop needs.  Reads are
  timed to complete one margin before a loop deadline, so the loop sees the freshest sample.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from bench.cosim.block import Block, Port, StopSimulation
from bench.errors import ConfigError, HardwareError
from bench.hil.bno055 import BURST_LEN, Bno055, ImuSample
from bench.hil.dronecan_esc import command_value
from bench.hil.esc_codec import EscCodec, EscHeartbeat, EscStatus
from bench.hil.realtime import try_realtime

#: plant outputs the bridge measures, from the IMU sample
_IMU_OUTPUTS = ("phi", "theta", "psi", "p", "q", "r", "acc_x", "acc_y", "acc_z")
#: eq. (10): [M1..M4] = MIX @ [f_t, tau_x, tau_y, tau_z]
MIX = np.array([[1.0, -1.0, 0.0, -1.0],
                [1.0, 0.0, -1.0, 1.0],
                [1.0, 1.0, 0.0, -1.0],
                [1.0, 0.0, 1.0, 1.0]])

#: every watchdog reason (the ``failsafe`` event's ``reason``)
REASONS = ("operator_stop", "nonfinite_command", "attitude_limit", "can_error", "imu_stale", "esc_silent")

#: a read is timed to complete this long before a loop deadline [s] (ours: OS and pty/USB latency)
IMU_READ_MARGIN_S = 0.001
#: received CAN frames are drained this often [ns] (ours: ESC Status at 10-50 Hz, watched over
#: 0.5 s; a 5 ms wait costs nothing there, and the I/O thread wakes 200 times a second, not 1000)
CAN_DRAIN_NS = 5_000_000


class CommandRamp:
    """Rate limit on M* per motor, over the time elapsed since the last send.

    Parameters
    ----------
    ramp_per_s : float
        Largest change of M* per second [1/s].
    n : int
        Number of motors.

    Usage: ``m = ramp.limit(target, now_ns)``, send ``m``, then ``ramp.sent(m, t_ns)`` with the
    time the send returned: the allowance runs from the end of one send to the start of the
    next, never more than the time between them on the wire.  Before the first send the last
    command is taken as zero sent at the first :meth:`limit` call, so the first command is zero.
    """

    def __init__(self, ramp_per_s: float, n: int = 4):
        self.ramp_per_s = float(ramp_per_s)
        self.m_star = [0.0] * n
        self.last_ns: int | None = None

    def limit(self, target, now_ns: int) -> list[float]:
        """``target`` moved towards from the last sent M* by at most ramp x elapsed."""
        if self.last_ns is None:
            self.last_ns = now_ns
        step = self.ramp_per_s * max(0, now_ns - self.last_ns) * 1e-9
        # plain floats: four values, where numpy's per-call overhead would be most of the cost
        return [min(max(float(x), m - step), m + step) for x, m in zip(target, self.m_star)]

    def sent(self, m_star, now_ns: int) -> None:
        """Record what was sent (a value per motor, or one for all) at ``now_ns``."""
        n = len(self.m_star)
        self.m_star = [float(m_star)] * n if np.ndim(m_star) == 0 else [float(x) for x in m_star]
        self.last_ns = now_ns


class HilIO:
    """Devices of a HIL session: CAN link + ESC codec, BNO055 driver, the I/O and zero-stream threads.

    Parameters
    ----------
    can : CanLink
    codec : EscCodec
    imu : Bno055
    motors : sequence of 4 int
        RawCommand index of motors M1..M4.
    rate_hz : float
        Loop rate [Hz]: the zero stream's rate.
    fusion_rate_hz : float
        Rate the IMU delivers new data [Hz]; it is read at ``min(rate_hz, fusion_rate_hz)``.
    ramp_per_s : float
        Largest change of M* per second [1/s] (:class:`CommandRamp`).
    imu_baud : int
        The IMU's UART rate [bit/s] (a read's wire time, to time it before a deadline).
    realtime : bool
        Ask for SCHED_FIFO in the I/O thread (45) and the zero stream (44), below the loop's 50.

    Raw frames are recorded by the links' hooks (:class:`~bench.hil.can_link.CanLink`,
    :class:`~bench.hil.serial_link.SerialLink`), set by the session.
    """

    def __init__(self, can, codec: EscCodec, imu: Bno055, *, motors=(0, 1, 2, 3), rate_hz: float = 100.0,
                 fusion_rate_hz: float = 100.0, ramp_per_s: float = 20.0, imu_baud: int = 115200,
                 realtime: bool = False):
        self.can = can
        self.codec = codec
        self.imu = imu
        self.motors = list(motors)
        self.n_cmd = max(self.motors) + 1
        self.period_ns = int(round(1e9 / rate_hz))
        self.read_period_ns = max(self.period_ns, int(round(1e9 / fusion_rate_hz)))
        # request (4 bytes) + response header (2) + burst, 10 bits a byte, plus the margin
        self._read_lead_ns = int(((4 + 2 + BURST_LEN) * 10.0 / imu_baud + IMU_READ_MARGIN_S) * 1e9)
        self._read_anchor_ns = time.monotonic_ns()
        self.ramp = CommandRamp(ramp_per_s)
        self._lock = threading.Lock()       # the IMU sample and ESC status tables
        self._send_lock = threading.Lock()  # codec state, the ramp and the link between senders
        self.sample: ImuSample | None = None
        self.samples = 0
        self.imu_errors = 0
        self.last_imu_error: str | None = None
        self.status: dict[int, EscStatus] = {}
        self.status_t: dict[int, int] = {}
        self.status_count = 0
        self.sent_nonzero = False
        self.can_failed = False
        self.zero_stream_sends = 0
        self._streaming = False
        self._stream_on = threading.Event()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._t0 = time.monotonic()
        self._last_node_status = 0.0
        self.realtime = realtime
        self.notes: list[str] = []

    # -- threads -----------------------------------------------------------------------------
    def start_zero_stream(self) -> None:
        """Start the zero stream (right after the link opens: before the IMU is configured)."""
        self.stream_zeros(True)
        self._spawn("hil-zeros", self._zero_stream)

    def start(self) -> None:
        """Start the I/O thread (IMU reads, CAN receive, NodeStatus)."""
        self._spawn("hil-io", self._run)

    def _spawn(self, name: str, target) -> None:
        t = threading.Thread(target=target, name=name, daemon=True)
        t.start()
        self._threads.append(t)

    def stop(self) -> None:
        """Stop the I/O and zero-stream threads (waits up to 1 s for each)."""
        self._stop.set()
        self._stream_on.set()  # wake the zero stream so it sees the stop
        for t in self._threads:
            t.join(timeout=1.0)

    def stream_zeros(self, on: bool) -> None:
        """Zero commands at the loop rate whenever no command was sent for a period (``on``), or
        none (``off``: the loop or the motor test owns the commands from the next send)."""
        with self._send_lock:  # the stream's check-and-send cannot straddle a change of owner
            self._streaming = on
            if on:
                self._stream_on.set()
            else:
                self._stream_on.clear()

    def _zero_stream(self) -> None:
        if self.realtime:
            try_realtime(priority=44)  # below the I/O thread: its work is one send a period
        period = self.period_ns
        while not self._stop.is_set():
            # off: sleep until switched on (no wake-ups, no GIL, while the loop owns the commands)
            self._stream_on.wait(0.5)
            with self._send_lock:
                now = time.monotonic_ns()
                last = self.ramp.last_ns
                if self._streaming and (last is None or now - last >= period):
                    self._zero_locked()
                    self.zero_stream_sends += 1
                    last = self.ramp.last_ns
            wait_ns = period if last is None else last + period - time.monotonic_ns()
            self._stop.wait(min(max(wait_ns, 0), period) * 1e-9)

    def align_imu_reads(self, deadline_ns: int) -> None:
        """Time the reads to complete just before ``deadline_ns + j * read period`` (a loop deadline)."""
        self._read_anchor_ns = deadline_ns

    def _next_read_ns(self, now_ns: int) -> int:
        p = self.read_period_ns
        target = self._read_anchor_ns - self._read_lead_ns
        return target + (-(-(now_ns - target) // p)) * p  # the first slot at or after now

    def _run(self) -> None:
        if self.realtime:
            # the IMU and ESC data path is part of the loop: just below the loop thread's priority
            self.notes = try_realtime(priority=45)
        next_read = next_drain = time.monotonic_ns()
        while not self._stop.is_set():
            now = time.monotonic_ns()
            if now >= next_read:
                self._read_imu()
                next_read = self._next_read_ns(time.monotonic_ns() + 1)
            if now >= next_drain:
                self._drain_can()
                next_drain = now + CAN_DRAIN_NS
            if now * 1e-9 - self._last_node_status >= 1.0:
                self._last_node_status = now * 1e-9
                with self._send_lock:  # the codec's transfer ids are shared with the commands
                    for can_id, data in self.codec.node_status(int(now * 1e-9 - self._t0)):
                        self.can.send(can_id, data, extended=True)
            # on time for the next read and the next drain (each wake-up takes the GIL a moment)
            time.sleep(max(0.0, (min(next_read, next_drain) - time.monotonic_ns()) * 1e-9))

    def _read_imu(self) -> None:
        try:
            s = self.imu.read_sample()
            with self._lock:
                self.sample = s
                self.samples += 1
        except HardwareError as exc:
            self.imu_errors += 1
            self.last_imu_error = str(exc)
        except Exception as exc:  # noqa: BLE001 - a decoding bug must not kill the thread
            self.imu_errors += 1
            self.last_imu_error = f"{type(exc).__name__}: {exc}"

    def _drain_can(self) -> None:
        for _ in range(64):
            msg = self.can.recv(0.0)
            if msg is None:
                return
            t_ns = time.monotonic_ns()
            got = self.codec.feed(msg.arbitration_id, bytes(msg.data), t_ns)
            if isinstance(got, (EscStatus, EscHeartbeat)):
                with self._lock:
                    if isinstance(got, EscStatus):
                        self.status[got.esc_index] = got
                    self.status_t[got.esc_index] = t_ns
                    self.status_count += 1

    # -- commands ----------------------------------------------------------------------------
    def _send_raw(self, raw_by_motor) -> bool:
        cmd = [0] * self.n_cmd
        for i, idx in enumerate(self.motors):
            cmd[idx] = int(raw_by_motor[i])
        ok = True
        for can_id, data in self.codec.raw_command(cmd):
            ok &= self.can.send(can_id, data, extended=self.codec.extended)
        if not ok:
            self.can_failed = True
        elif any(cmd):
            self.sent_nonzero = True
        return ok

    def send_m_star(self, target) -> tuple[bool, list[int]]:
        """Send M* ``target`` per motor (M1..M4) through the ramp.

        Returns
        -------
        ok : bool
            False on a bus error (the ramp keeps the last command the ESC received).
        raw : list of int
            The RawCommand values sent.
        """
        with self._send_lock:
            m = self.ramp.limit(target, time.monotonic_ns())
            raw = [command_value(x) for x in m]
            ok = self._send_raw(raw)
            if ok:  # stamped once on the wire: the next change is bounded by the time since then
                self.ramp.sent(m, time.monotonic_ns())
        return ok, raw

    def send_zero(self) -> bool:
        """Send zero to every motor at once (not ramped); False on a bus error."""
        with self._send_lock:
            return self._zero_locked()

    def _zero_locked(self) -> bool:
        ok = self._send_raw([0, 0, 0, 0])
        # a failed zero resets the ramp too: the next command starts from zero
        self.ramp.sent(0.0, time.monotonic_ns())
        return ok

    # -- loop-thread API ---------------------------------------------------------------------
    def latest(self) -> tuple[ImuSample | None, int]:
        """The latest IMU sample (``None`` before the first) and the number of samples so far."""
        with self._lock:
            return self.sample, self.samples

    def esc_heard(self) -> set[int]:
        """Indices of the ESCs whose Status has been heard."""
        with self._lock:
            return set(self.status_t)

    def oldest_status_age_s(self, escs) -> float:
        """Age [s] of the oldest last-Status among ``escs`` (inf if one was never heard)."""
        now = time.monotonic_ns()
        with self._lock:
            ages = [(now - self.status_t[e]) * 1e-9 if e in self.status_t else math.inf for e in escs]
        return max(ages) if ages else math.inf

    def stats(self) -> dict:
        """Counters for the session summary: IMU, ESC Status, CAN link, protocol errors, zero-stream sends."""
        return {"imu_samples": self.samples, "imu_errors": self.imu_errors, **self.imu.stats(),
                "imu_read_hz": 1e9 / self.read_period_ns, "esc_status": self.status_count,
                "can": self.can.stats(), "protocol_errors": self.codec.errors,
                "zero_stream_sends": self.zero_stream_sends}


@dataclass(frozen=True)
class Envelope:
    """Attitude and rate envelope of the rig: beyond it the watchdog stops with ``attitude_limit``.

    Parameters
    ----------
    max_roll_rad, max_pitch_rad : float
        Largest |phi|, |theta| [rad] (default 45 deg, ours).
    max_rate_rad_s : float
        Largest |p|, |q|, |r| [rad/s] (ours).
    """

    max_roll_rad: float = math.radians(45.0)
    max_pitch_rad: float = math.radians(45.0)
    max_rate_rad_s: float = 6.0

    def violation(self, s: ImuSample) -> str | None:
        """What ``s`` exceeds, as text, or ``None`` inside the envelope."""
        for name, v, lim in (("|phi|", s.phi, self.max_roll_rad), ("|theta|", s.theta, self.max_pitch_rad)):
            if abs(v) > lim:
                return f"{name} {math.degrees(abs(v)):.1f} deg > {math.degrees(lim):.1f} deg"
        for name, v in (("p", s.p), ("q", s.q), ("r", s.r)):
            if abs(v) > self.max_rate_rad_s:
                return f"|{name}| {abs(v):.2f} rad/s > {self.max_rate_rad_s:g} rad/s"
        return None


class HILBridge(Block):
    """The plant replaced by hardware (see the module docstring).

    Parameters
    ----------
    name : str
    io : HilIO
        The devices (built by the session).
    inputs, outputs : tuple of Port, optional
        The replaced plant's ports (default: the quadrotor's command inputs and IMU outputs).
    armed : bool
        False: every command sent is zero (dry run / pre-flight).
    max_command : float
        Cap on M* [1] (the ramp is the io's).
    imu_stale_s, esc_silent_s : float
        Watchdog thresholds [s].
    envelope : Envelope, optional
        Attitude and rate limits (default :class:`Envelope`).
    stop_flag : threading.Event, optional
        Set by the SIGINT/SIGTERM handler: the next step stops with ``operator_stop``.
    on_event : callable(kind, **fields), optional
        Session events (``first_nonzero_command``).
    lateness_ns : callable() -> int, optional
        The current period's lateness [ns] (the pacer's).
    """

    feedthrough = False

    def __init__(self, name: str, *, io: HilIO | None = None, inputs=None, outputs=None,
                 armed: bool = False, max_command: float = 1.0, imu_stale_s: float = 0.03,
                 esc_silent_s: float = 0.5, envelope: Envelope | None = None, stop_flag=None,
                 period_ticks: int = 1, on_event=None, lateness_ns=None):
        if io is None:
            raise ConfigError(f"hil_bridge {name!r}: it is created by a HIL session (bench hil CASE.yaml), "
                              "which opens the devices; a system file cannot open them by itself")
        if inputs is None:
            names = ("f_t_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd")
            inputs = tuple(Port(n, "1", default=0.0) for n in names)
        if outputs is None:
            units = {"phi": "rad", "theta": "rad", "psi": "rad", "p": "rad/s", "q": "rad/s", "r": "rad/s"}
            outputs = tuple(Port(n, units.get(n, "m/s2")) for n in _IMU_OUTPUTS)
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        super().__init__(name, period_ticks=period_ticks)
        for i, p in enumerate(self.inputs):
            if p.default is not None:
                self.u[i] = p.default
        names = [p.name for p in self.inputs]
        if all(f"m{i}_cmd" in names for i in range(1, 5)):
            self._mode = "motors"
            self._in = [names.index(f"m{i}_cmd") for i in range(1, 5)]
        else:
            missing = [n for n in ("f_t_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd") if n not in names]
            if missing:
                raise ConfigError(f"hil_bridge {name!r}: the plant has no command input {missing[0]!r}; "
                                  f"inputs: {', '.join(names)}")
            self._mode = "commands"
            self._in = [names.index(n) for n in ("f_t_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd")]
        out_names = [p.name for p in self.outputs]
        # the plant's topics (/plant/attitude, /plant/rates, /plant/accel) for the IMU outputs;
        # a session replacing a plant block copies that block's groups instead
        groups = {"attitude": ("phi", "theta", "psi"), "rates": ("p", "q", "r"),
                  "accel": ("acc_x", "acc_y", "acc_z")}
        self.output_groups = {k: v for k, v in groups.items() if all(n in out_names for n in v)}
        self._out = [(out_names.index(n), n) for n in _IMU_OUTPUTS if n in out_names]
        self._sat = [out_names.index(f"sat_{i}") if f"sat_{i}" in out_names else -1 for i in range(1, 5)]
        self.io = io
        self.armed = armed
        self.max_command = max_command
        self.imu_stale_s = imu_stale_s
        self.esc_silent_s = esc_silent_s
        self.envelope = envelope or Envelope()
        self.stop_flag = stop_flag
        self.on_event = on_event
        self.lateness_ns = lateness_ns
        self.m_star = np.zeros(4)  # last M* sent per motor
        self.escs = sorted(set(io.motors))
        self.failsafe_reason: str | None = None
        self.failsafe_detail: str = ""
        self.first_nonzero_ns: int | None = None
        self._sample: ImuSample | None = None
        self._last_samples = -1
        self._last_sample_ns = self._start_ns = 0
        self._stepped = False

    # -- block hooks -------------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        # a sample read before the loop started counts from the start (no false imu_stale at t0)
        self._start_ns = self._last_sample_ns = time.monotonic_ns()
        self._stepped = False
        self.output(t0)

    def output(self, t: float) -> None:
        sample, count = self.io.latest()
        if sample is None:
            return
        if count != self._last_samples:
            self._last_samples = count
            self._sample = sample
            # staleness is measured from when the sample was read, not when the loop noticed it
            self._last_sample_ns = max(sample.t_ns, self._start_ns)
            y = self.y
            vals = {"phi": sample.phi, "theta": sample.theta, "psi": sample.psi, "p": sample.p,
                    "q": sample.q, "r": sample.r, "acc_x": sample.acc[0], "acc_y": sample.acc[1],
                    "acc_z": sample.acc[2]}
            for i, n in self._out:
                y[i] = vals[n]

    def motor_commands(self) -> np.ndarray:
        """M_cmd per motor from the inputs (eq. 10), not yet clamped; NaN passes through."""
        u = self.u[self._in]
        return u if self._mode == "motors" else MIX @ u

    def _first_step(self, now: int) -> None:
        self._stepped = True
        # the loop owns the commands from here; the IMU reads line up with its deadlines
        self.io.stream_zeros(False)
        late = self.lateness_ns() if self.lateness_ns is not None else 0
        self.io.align_imu_reads(now - late)
        # the staleness clock starts at the first step: between initialize() and here the
        # master starts its observers on this thread
        self._last_sample_ns = max(self._last_sample_ns, now)

    def step(self, t: float, h: float) -> None:
        now = time.monotonic_ns()
        if not self._stepped:
            self._first_step(now)
        m = self.motor_commands()
        reason = detail = None
        if self.stop_flag is not None and self.stop_flag.is_set():
            reason, detail = "operator_stop", "SIGINT/SIGTERM"
        elif not np.all(np.isfinite(m)):
            reason, detail = "nonfinite_command", f"motor commands {m.tolist()}"
        elif self._sample is not None and (outside := self.envelope.violation(self._sample)):
            reason, detail = "attitude_limit", outside
        if reason is None:
            clamped = np.clip(m, 0.0, 1.0)
            for i, j in enumerate(self._sat):
                if j >= 0:
                    self.y[j] = float(clamped[i] != m[i])
            target = np.minimum(np.sqrt(clamped), self.max_command) if self.armed else np.zeros(4)
            ok, raw = self.io.send_m_star(target)
            self.m_star[:] = self.io.ramp.m_star
            if any(raw) and self.first_nonzero_ns is None:
                self.first_nonzero_ns = now
                if self.on_event:
                    self.on_event("first_nonzero_command", cmd=raw)
            if not ok:
                reason, detail = "can_error", str(self.io.can.last_error)
        # the IMU's health is the age of its latest sample now, not of the one the output pass saw
        # (a long period of the loop's own work is a missed period, not a silent IMU)
        latest, count = self.io.latest()
        if latest is not None and count != self._last_samples:
            self._last_sample_ns = max(latest.t_ns, self._last_sample_ns)
        age_ns = now - self._last_sample_ns
        # a host stall (the whole process frozen, this period starting late) is a missed period
        # of the loop, reported as such; it is not the IMU going stale, so the period's own
        # lateness is not held against the IMU
        late_ns = self.lateness_ns() if self.lateness_ns is not None else 0
        if reason is None and (age_ns - late_ns) * 1e-9 > self.imu_stale_s:
            reason = "imu_stale"
            detail = (f"no IMU sample for {age_ns * 1e-6:.0f} ms (limit {self.imu_stale_s * 1e3:.0f} ms"
                      + (f", loop {late_ns * 1e-6:.0f} ms late" if late_ns else "")
                      + f"); last error: {self.io.last_imu_error}")
        if reason is None:
            age = self.io.oldest_status_age_s(self.escs)
            if age > self.esc_silent_s:
                reason, detail = "esc_silent", f"no ESC Status for {age:.2f} s from ESCs {self.escs}"
        if reason is not None:
            self.failsafe_reason, self.failsafe_detail = reason, detail
            self.io.send_zero()
            self.m_star[:] = 0.0
            self.io.stream_zeros(True)
            raise StopSimulation(reason)

    def terminate(self) -> None:
        # every exit path the process controls sends zeros (the session then holds them)
        try:
            self.io.send_zero()
        except Exception:  # noqa: BLE001 - the session's failsafe retries
            pass
        self.m_star[:] = 0.0
        self.io.stream_zeros(True)
