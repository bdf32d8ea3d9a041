"""The HIL bridge: a block with the plant's ports whose commands go out over CAN and whose
outputs come in from the IMU over serial.  Registry kind ``hil_bridge``.

A HIL session builds the case's system with the plant replaced by :class:`HILBridge` (same port
names, so every connection of the case still fits) and paces the master at the loop rate.

* :class:`HilIO` owns the devices.  An I/O thread polls the BNO055 back to back (a 24-byte burst
  is ~2.6 ms of wire time at 115200 baud, so the loop never waits for the UART; at loop rates
  above the 100 Hz fusion rate the IMU data are held between updates), drains received CAN frames
  (ESC Status, NodeStatus) and sends the bench's NodeStatus at 1 Hz.  The loop thread sends the
  RawCommands.
* :class:`HILBridge` is the block.  ``output`` copies the latest IMU sample into the plant's
  output ports (phi, theta, psi, p, q, r, acc_x..z; other plant outputs are held at 0, the
  ``sat_i`` flags report the bridge's own clamping).  ``step`` mixes the normalised commands to
  the four motors (eq. 10), clamps each M_cmd to [0, 1], takes M* = sqrt(M_cmd) (eq. 7-8),
  applies the limits and ramp, sends round(8191 M*) when armed (zero otherwise), and runs the
  watchdog: it raises :class:`~bench.cosim.block.StopSimulation` with exactly one of the reasons
  ``operator_stop``, ``nonfinite_command``, ``can_error``, ``imu_stale``, ``esc_silent``.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from bench.cosim.block import Block, Port, StopSimulation
from bench.errors import ConfigError, HardwareError
from bench.hil.bno055 import Bno055, ImuSample
from bench.hil.dronecan_esc import EscHeartbeat, EscStatus, command_value

#: plant outputs the bridge measures, from the IMU sample
_IMU_OUTPUTS = ("phi", "theta", "psi", "p", "q", "r", "acc_x", "acc_y", "acc_z")
#: eq. (10): [M1..M4] = MIX @ [f_t, tau_x, tau_y, tau_z]
MIX = np.array([[1.0, -1.0, 0.0, -1.0],
                [1.0, 0.0, -1.0, 1.0],
                [1.0, 1.0, 0.0, -1.0],
                [1.0, 0.0, 1.0, 1.0]])

REASONS = ("operator_stop", "nonfinite_command", "can_error", "imu_stale", "esc_silent")


class HilIO:
    """Devices of a HIL session: CAN link + ESC codec, BNO055 driver, the I/O thread.

    Parameters
    ----------
    can : CanLink
    codec : DroneCanCodec or DbcEscCodec
    imu : Bno055
    motors : sequence of 4 int
        RawCommand index of motors M1..M4.
    imu_min_interval_s : float
        Least time between two IMU reads [s]; 0 polls back to back (the freshest sample the
        UART allows, ~3 ms apart at 115200 baud).
    realtime : bool
        Ask for SCHED_FIFO (priority 45, below the loop thread's 50) in the I/O thread.

    Raw frames are recorded by the links' hooks (:class:`~bench.hil.can_link.CanLink`,
    :class:`~bench.hil.serial_link.SerialLink`), set by the session.
    """

    def __init__(self, can, codec, imu: Bno055, *, motors=(0, 1, 2, 3), imu_min_interval_s: float = 0.0,
                 realtime: bool = False):
        self.can = can
        self.codec = codec
        self.imu = imu
        self.motors = list(motors)
        self.n_cmd = max(self.motors) + 1
        self.imu_min_interval_s = imu_min_interval_s
        self._lock = threading.Lock()
        self.sample: ImuSample | None = None
        self.samples = 0
        self.imu_errors = 0
        self.last_imu_error: str | None = None
        self.status: dict[int, EscStatus] = {}
        self.status_t: dict[int, int] = {}
        self.status_count = 0
        self.sent_nonzero = False
        self.can_failed = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = time.monotonic()
        self._last_node_status = 0.0
        self.extended = getattr(codec, "extended", True)
        self.realtime = realtime
        self.notes: list[str] = []

    # -- the I/O thread ----------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="hil-io", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)

    def _run(self) -> None:
        if self.realtime:
            from bench.hil.realtime import try_realtime

            # the IMU and ESC data path is part of the loop: just below the loop thread's priority
            self.notes = try_realtime(priority=45)
        next_imu = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_imu:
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
                next_imu = now + self.imu_min_interval_s
            self._drain_can()
            if now - self._last_node_status >= 1.0 and hasattr(self.codec, "node_status"):
                self._last_node_status = now
                for can_id, data in self.codec.node_status(int(now - self._t0)):
                    self.can.send(can_id, data, extended=True)
            if self.imu_min_interval_s:
                time.sleep(min(0.001, max(0.0, next_imu - time.monotonic())))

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

    # -- loop-thread API ---------------------------------------------------------------------
    def latest(self) -> tuple[ImuSample | None, int]:
        with self._lock:
            return self.sample, self.samples

    def send_motor_commands(self, raw_by_motor) -> bool:
        """Send one command with ``raw_by_motor[i]`` at index ``motors[i]``; False on a bus error."""
        cmd = [0] * self.n_cmd
        for i, idx in enumerate(self.motors):
            cmd[idx] = int(raw_by_motor[i])
        if any(cmd):
            self.sent_nonzero = True
        ok = True
        for can_id, data in self.codec.raw_command(cmd):
            ok &= self.can.send(can_id, data, extended=self.extended)
        if not ok:
            self.can_failed = True
        return ok

    def send_zero(self) -> bool:
        return self.send_motor_commands([0, 0, 0, 0])

    def esc_heard(self) -> set[int]:
        with self._lock:
            return set(self.status_t)

    def oldest_status_age_s(self, escs) -> float:
        """Age [s] of the oldest last-Status among ``escs`` (inf if one was never heard)."""
        now = time.monotonic_ns()
        with self._lock:
            ages = [(now - self.status_t[e]) * 1e-9 if e in self.status_t else math.inf for e in escs]
        return max(ages) if ages else math.inf

    def stats(self) -> dict:
        return {"imu_samples": self.samples, "imu_errors": self.imu_errors, **self.imu.stats(),
                "esc_status": self.status_count, "can": self.can.stats(),
                "protocol_errors": getattr(self.codec, "errors", 0)}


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
    max_command, ramp_per_s : float
        Cap on M* and its maximum rate of change [1/s].
    imu_stale_s, esc_silent_s : float
        Watchdog thresholds [s].
    stop_flag : threading.Event, optional
        Set by the SIGINT/SIGTERM handler: the next step stops with ``operator_stop``.
    """

    feedthrough = False

    def __init__(self, name: str, *, io: HilIO | None = None, inputs=None, outputs=None,
                 armed: bool = False, max_command: float = 1.0, ramp_per_s: float = 20.0,
                 imu_stale_s: float = 0.03, esc_silent_s: float = 0.5, stop_flag=None,
                 period_ticks: int = 1, on_event=None, lateness_ns=None):
        if io is None:
            raise ConfigError(f"hil_bridge {name!r}: it is created by a HIL session (bench hil CASE.yaml), "
                              "which opens the devices; a system file cannot open them by itself")
        if inputs is None:
            inputs = tuple(Port(n, "1", default=0.0) for n in ("f_t_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd"))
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
        self.ramp_per_s = ramp_per_s
        self.imu_stale_s = imu_stale_s
        self.esc_silent_s = esc_silent_s
        self.stop_flag = stop_flag
        self.on_event = on_event
        #: callable giving the current period's lateness [ns] (the pacer's), or None
        self.lateness_ns = lateness_ns
        self.m_star = np.zeros(4)  # last M* sent per motor
        self.escs = sorted(set(io.motors))
        self.failsafe_reason: str | None = None
        self.failsafe_detail: str = ""
        self.first_nonzero_ns: int | None = None
        self._last_samples = -1
        self._last_sample_ns = self._start_ns = 0
        self._last_step_ns: int | None = None

    # -- block hooks -------------------------------------------------------------------------
    def initialize(self, t0: float) -> None:
        # a sample read before the loop started counts from the start (no false imu_stale at t0)
        self._start_ns = self._last_sample_ns = time.monotonic_ns()
        self._last_step_ns = None
        self.output(t0)

    def output(self, t: float) -> None:
        sample, count = self.io.latest()
        if sample is None:
            return
        if count != self._last_samples:
            self._last_samples = count
            # staleness is measured from when the sample was read, not when the loop noticed it
            self._last_sample_ns = max(sample.t_ns, self._start_ns)
            y = self.y
            vals = {"phi": sample.phi, "theta": sample.theta, "psi": sample.psi, "p": sample.p,
                    "q": sample.q, "r": sample.r, "acc_x": sample.acc[0], "acc_y": sample.acc[1],
                    "acc_z": sample.acc[2]}
            for i, n in self._out:
                y[i] = vals[n]

    def motor_commands(self) -> np.ndarray:
        """M_cmd per motor from the inputs (eq. 10), clamped to [0, 1]; NaN passes through."""
        u = self.u[self._in]
        m = u if self._mode == "motors" else MIX @ u
        return m

    def step(self, t: float, h: float) -> None:
        now = time.monotonic_ns()
        if self._last_step_ns is None:
            # the staleness clock starts at the first step: between initialize() and here the
            # master starts its observers (the recorder writes its schemas) on this thread
            self._last_sample_ns = max(self._last_sample_ns, now)
        dt = h if self._last_step_ns is None else max(h, (now - self._last_step_ns) * 1e-9)
        self._last_step_ns = now
        m = self.motor_commands()
        reason = detail = None
        if self.stop_flag is not None and self.stop_flag.is_set():
            reason, detail = "operator_stop", "SIGINT/SIGTERM"
        elif not np.all(np.isfinite(m)):
            reason, detail = "nonfinite_command", f"motor commands {m.tolist()}"
        if reason is None:
            clamped = np.clip(m, 0.0, 1.0)
            for i, j in enumerate(self._sat):
                if j >= 0:
                    self.y[j] = float(clamped[i] != m[i])
            target = np.minimum(np.sqrt(clamped), self.max_command) if self.armed else np.zeros(4)
            step_max = self.ramp_per_s * dt
            self.m_star = np.clip(target, self.m_star - step_max, self.m_star + step_max)
            raw = [command_value(x) for x in self.m_star]
            if any(raw) and self.first_nonzero_ns is None:
                self.first_nonzero_ns = now
                if self.on_event:
                    self.on_event("first_nonzero_command", cmd=raw)
            if not self.io.send_motor_commands(raw):
                reason, detail = "can_error", str(self.io.can.last_error)
        age_ns = now - self._last_sample_ns
        # a host stall (the whole process frozen, this period starting late) is an overrun of
        # the loop, reported as such; it is not the IMU going stale, so the period's own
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
            raise StopSimulation(reason)

    def terminate(self) -> None:
        # every exit path the process controls sends zeros (the session then holds them 0.5 s)
        try:
            self.io.send_zero()
        except Exception:  # noqa: BLE001 - the session's failsafe retries
            pass
        self.m_star[:] = 0.0
