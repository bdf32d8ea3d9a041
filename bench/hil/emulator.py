"""The emulated rig: a plant stepped in real time behind an emulated ESC (CAN) and BNO055 (serial).

Usage: ``bench emulate rig --can pty --serial pty`` (or ``run_rig(can="pty", serial="pty")``).

The rig runs in its own process.  ``pty`` creates a
pseudo-terminal pair per link and prints the device paths as one JSON line on stdout, e.g.
``{"can": {"interface": "slcan", "channel": "/dev/pts/5"}, "serial": "/dev/pts/6", ...}``: on the
CAN pty the rig plays a Lawicel (slcan) USB-CAN adapter, on the serial pty a BNO055 in UART mode.
Instead of ``pty`` a device path or pyserial URL puts the rig on a real port (standing in for the
vehicle in front of a real flight controller).

One thread, one ``select`` loop: the plant steps on an absolute 1 ms grid; CAN lines and serial
requests are handled as they arrive; serial responses leave paced at the configured baud (10 bits
a byte, 8N1) because a pty ignores baud: a 24-byte burst read is ~2.6 ms of wire time at 115200.
The rig keeps its own end of each pty's slave open, so the bench can open, close and reopen it.

A rig spawned by a bench session dies with it: it is given the read end of a *liveness pipe*
(``--liveness-fd``) whose write end only the bench holds, and stops (logging ``rig_stop`` with
``reason: parent_gone``) as soon as the pipe reports end-of-file, however the bench ended,
SIGKILL included.  On every exit it drops its real-time priority before it shuts down.

Decisions
---------
A liveness pipe rather than ``PR_SET_PDEATHSIG``: the kernel closes the write end when the bench
process dies, on any POSIX system; the read end survives ``exec`` (``pass_fds``) without a
``preexec_fn`` (unsafe in a process with threads); it sits in the rig's own ``select`` next to
its ports, so the rig notices within one 1 ms tick; and it follows the bench *process*, whereas
the death signal follows the thread that forked (a rig started from a worker thread would be
killed when that thread ends).
"""

from __future__ import annotations

import io
import json
import os
import select
import signal
import sys
import time
import tty
from collections import deque

from bench.errors import ConfigError, HardwareError
from bench.hil import bno055 as B
from bench.hil.emu_devices import EmulatedBno055, EmulatedEsc, Fault, Faults, JsonLog
from bench.hil.realtime import current_scheduling, restore_scheduling, try_realtime
from bench.hil.slcan import SlcanFrame, SlcanParser, encode_frame


class FdPort:
    """A non-blocking byte port on a file descriptor (pty master or an opened device)."""

    def __init__(self, fd: int, path: str, keep_fd: int | None = None):
        self.fd = fd
        self.path = path
        self._keep = keep_fd
        os.set_blocking(fd, False)
        self._out = bytearray()
        self.closed = False

    @classmethod
    def pty(cls) -> "FdPort":
        """A new pseudo-terminal pair in raw mode: the rig keeps the master, the bench opens ``path``."""
        master, slave = os.openpty()
        # raw mode before the bench opens it: no echo, no line editing, no CR/LF translation
        tty.setraw(slave)
        tty.setraw(master)
        return cls(master, os.ttyname(slave), keep_fd=slave)

    @classmethod
    def device(cls, path: str, baud: int) -> "FdPort":
        """A real port (device path or pyserial URL) at ``baud``, non-blocking."""
        import serial

        try:
            port = serial.serial_for_url(path, baudrate=baud, timeout=0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise HardwareError(f"emulated rig: cannot open {path}: {exc}") from None
        try:
            fd = port.fileno()
        except (io.UnsupportedOperation, AttributeError):
            port.close()
            raise HardwareError(f"emulated rig: {path} has no file descriptor (the rig needs a device path "
                                "or 'pty')") from None
        p = cls(fd, path)
        p._serial = port  # keep it alive
        return p

    def read(self) -> bytes:
        """The bytes waiting (``b""`` when none, or when the other end is closed)."""
        if self.closed:
            return b""
        try:
            return os.read(self.fd, 4096)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:  # EIO: nobody has the slave open right now
            return b""

    def write(self, data: bytes) -> None:
        """Queue ``data`` and send what the port takes now (the rest on :meth:`flush`)."""
        if self.closed:
            return
        self._out += data
        self.flush()

    def flush(self) -> None:
        """Send queued bytes until the port would block; lost if the other end has gone."""
        while self._out and not self.closed:
            try:
                n = os.write(self.fd, self._out)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self._out.clear()  # the other end is gone; a real wire would lose the bytes too
                return
            del self._out[:n]

    def close(self) -> None:
        """Close the port and the kept slave end (idempotent)."""
        if not self.closed:
            self.closed = True
            for fd in (self.fd, self._keep):
                if fd is not None:
                    try:
                        os.close(fd)
                    except OSError:
                        pass


class Rig:
    """Plant + emulated ESC + emulated BNO055 on two ports.

    Parameters
    ----------
    can_port, serial_port : FdPort
    plant : Block
        A block with inputs ``m1_cmd..m4_cmd`` (motor commands M_cmd) and outputs ``phi, theta,
        psi, p, q, r, acc_x, acc_y, acc_z`` (e.g. ``QuadrotorBlock(rig="roll", input_mode="motors")``).
    step_s : float
        Plant step [s] (1 ms).
    baud : int
        Serial baud rate [bit/s] that paces the BNO055 responses.
    """

    STATE = ("phi", "theta", "psi", "p", "q", "r", "acc_x", "acc_y", "acc_z")

    def __init__(self, can_port: FdPort, serial_port: FdPort, plant, *, step_s: float = 1e-3,
                 baud: int = 115200, esc_timeout_s: float = 0.1, status_rate_hz: float = 20.0,
                 faults: list[Fault] | None = None, log_path=None, mapping: B.ImuMapping | None = None,
                 seed: int = 0, command_delay_s: float = 0.0, liveness_fd: int | None = None):
        self.can = can_port
        self.liveness_fd = liveness_fd
        self.stop_reason = "stopped"
        self.ser = serial_port
        self.plant = plant
        self.step_s = step_s
        self.byte_s = 10.0 / baud
        self.t0 = time.monotonic()
        self.log = JsonLog(log_path, clock=lambda: round(time.monotonic() - self.t0, 6))
        self.faults = Faults(faults or [], seed=seed, log=self.log)
        self.esc = EmulatedEsc(4, timeout_s=esc_timeout_s, status_rate_hz=status_rate_hz, log=self.log)
        self.imu = EmulatedBno055(mapping)
        self.slcan = SlcanParser()
        self.bno_parser = self.imu.parser
        try:
            self._in_idx = [plant.input_index(f"m{i}_cmd") for i in range(1, 5)]
            self._out_idx = {n: plant.output_index(n) for n in self.STATE}
        except KeyError as exc:
            raise ConfigError(f"emulated rig: the plant needs inputs m1_cmd..m4_cmd and outputs "
                              f"{', '.join(self.STATE)}; missing {exc}") from None
        self._serial_q: deque[tuple[float, bytes]] = deque()  # (time the byte is on the wire, byte)
        self._line_free = 0.0
        self._can_delayed: deque[tuple[float, int, bytes]] = deque()
        # the vehicle's measured command-to-response delay (Sec. 3.1.5), applied between the ESC
        # and the plant so the rig responds like the vehicle the controller was designed for
        self.command_delay_s = command_delay_s
        self._cmd_fifo: deque[tuple[float, list[float]]] = deque()
        self._m_applied = [0.0, 0.0, 0.0, 0.0]
        self.running = True
        self.k = 0

    # -- handlers ----------------------------------------------------------------------------
    def _on_can(self, data: bytes, now: float) -> None:
        for item in self.slcan.feed(data):
            if isinstance(item, str):
                self.can.write(b"\r")  # Lawicel OK for O, C, S6 ...
                if item in ("O", "C"):  # the bench opened / closed the channel
                    self.log("slcan_open" if item == "O" else "slcan_close")
                continue
            if not isinstance(item, SlcanFrame) or not item.extended or self.faults.drop_can():
                continue
            self.can.write(b"z\r")  # transmit acknowledged (python-can ignores it)
            self.esc.on_frame(item.arbitration_id, item.data, now)
            if self.faults.flight_t0 is None and self.esc.first_nonzero_t is not None:
                self.faults.flight_t0 = self.esc.first_nonzero_t

    def _on_serial(self, data: bytes, now: float) -> None:
        reqs = self.bno_parser.feed(data)
        if self.faults.get("imu_silent"):
            return
        for req in reqs:
            overrun = self.faults.get("overrun")
            resp = self.imu.handle(req, now, overrun_p=overrun.number(1.0) if overrun else 0.0,
                                   rng=self.faults.rng)
            garbage = self.faults.get("garbage")
            if garbage is not None:
                noise = bytes(self.faults.rng.randrange(256) for _ in range(len(resp) + 4))
                resp = noise + resp if garbage.param == "prefix" else noise
            latency = self.faults.get("latency")
            # the request itself took len * 10 bits of wire time to arrive
            start = max(now + (4 + len(req.data)) * self.byte_s, self._line_free)
            if latency is not None:
                start += latency.number(0.05)
            for i, b in enumerate(resp):
                self._serial_q.append((start + (i + 1) * self.byte_s, b))
            self._line_free = start + len(resp) * self.byte_s

    def _emit_serial(self, now: float) -> None:
        out = bytearray()
        q = self._serial_q
        while q and q[0][0] <= now:
            out.append(q.popleft()[1])
        if out:
            self.ser.write(bytes(out))

    def _send_can(self, frames, now: float) -> None:
        latency = self.faults.get("latency")
        for can_id, data in frames:
            if self.faults.get("can_drop") and self.faults.drop_can():
                continue
            if latency is not None:
                self._can_delayed.append((now + latency.number(0.05), can_id, data))
            else:
                self.can.write(encode_frame(can_id, data))
        while self._can_delayed and self._can_delayed[0][0] <= now:
            _, can_id, data = self._can_delayed.popleft()
            self.can.write(encode_frame(can_id, data))

    def _delayed_m_cmd(self, now: float) -> list[float]:
        m = self.esc.m_cmd()
        if self.command_delay_s <= 0:
            return m
        if self.esc.timed_out:  # the ESC's own timeout stops the motor at once
            self._cmd_fifo.clear()
            self._m_applied = [0.0] * 4
            return self._m_applied
        fifo = self._cmd_fifo
        if not fifo or fifo[-1][1] != m:
            fifo.append((now + self.command_delay_s, m))
        while fifo and fifo[0][0] <= now:
            self._m_applied = fifo.popleft()[1]
        return self._m_applied

    def _step_plant(self, now: float) -> None:
        p = self.plant
        m = self._delayed_m_cmd(now)
        for i, idx in enumerate(self._in_idx):
            p.u[idx] = m[i]
        t = self.k * self.step_s
        p.step(t, self.step_s)
        self.k += 1
        y = p.y
        state = {n: float(y[i]) for n, i in self._out_idx.items()}
        self.imu.update(now, state)
        self.state = state

    # -- loop --------------------------------------------------------------------------------
    def run(self, duration_s: float | None = None) -> None:
        """Run until SIGTERM/SIGINT, ``duration_s``, :attr:`running` cleared or the liveness pipe closed."""
        self.plant.initialize(0.0)
        self.plant.output(0.0)
        # one clock for everything the devices log: seconds since the rig started
        self.t0 = time.monotonic()
        clock = self._now
        next_tick = 0.0
        fds = [self.can.fd, self.ser.fd]
        while self.running:
            now = clock()
            if duration_s is not None and now >= duration_s:
                break
            wake = next_tick
            if self._serial_q:
                # bytes leave when due, woken at most every 0.25 ms (a few bytes at 115200 baud):
                # waking per byte (87 us) would cost the rig more CPU than the plant
                wake = min(wake, max(self._serial_q[0][0], now + 0.00025))
            timeout = max(0.0, wake - now)
            live = [fd for fd, port in zip(fds, (self.can, self.ser)) if not port.closed]
            if self.liveness_fd is not None:
                live.append(self.liveness_fd)
            try:
                readable, _, _ = select.select(live, [], [], timeout)
            except InterruptedError:
                continue
            now = clock()
            if self.can.fd in readable:
                data = self.can.read()
                if data:
                    self._on_can(data, now)
            if self.ser.fd in readable:
                data = self.ser.read()
                if data:
                    self._on_serial(data, now)
            # after the ports: what the bench sent last (its channel close) is handled first
            if self.liveness_fd in readable and self._parent_gone():
                self.stop_reason = "parent_gone"
                break
            self._emit_serial(now)
            self.can.flush()
            self.ser.flush()
            if now >= next_tick:
                self.faults.update(now)
                if self.faults.get("can_close") and not self.can.closed:
                    self.can.close()  # a cable pull: the bench's next send fails
                self.esc.check_timeout(now)
                if now - next_tick > 0.01:  # the host starved the rig: say so in its log
                    self.log("rig_late", by_s=round(now - next_tick, 4))
                # catch up on the absolute grid if the loop fell behind (never skip plant steps)
                n = 0
                while next_tick <= now and n < 50:
                    self._step_plant(now)
                    next_tick += self.step_s
                    n += 1
                if next_tick <= now:
                    next_tick = now + self.step_s
                if not self.faults.get("esc_status_stop"):
                    self._send_can(self.esc.due_frames(now), now)

    def _now(self) -> float:
        return time.monotonic() - self.t0

    def _parent_gone(self) -> bool:
        """The liveness pipe reports end-of-file: its writer, the bench, has gone."""
        try:
            data = os.read(self.liveness_fd, 64)
        except (BlockingIOError, InterruptedError):
            return False
        except OSError:
            return True
        return not data

    def close(self) -> None:
        """Log ``rig_stop`` with the counters, close the log, the ports and the plant."""
        self.log("rig_stop", reason=self.stop_reason, commands=self.esc.commands,
                 nonzero_commands=self.esc.nonzero_commands,
                 slcan_errors=self.slcan.errors, bno_errors=self.bno_parser.errors)
        self.log.close()
        self.can.close()
        self.ser.close()
        try:
            self.plant.terminate()
        except Exception:  # noqa: BLE001 - shutting down
            pass


def open_port(spec: str, baud: int) -> FdPort:
    """``pty`` -> a new pty pair; anything else -> a device path or pyserial URL."""
    return FdPort.pty() if spec == "pty" else FdPort.device(spec, baud)


def make_plant(kind: str = "quadrotor", params: dict | None = None):
    """The rig's plant from the block registry (default: the paper's quadrotor on the roll rig,
    driven by motor commands)."""
    from bench.cosim.registry import make_block

    p = dict(params or {})
    if kind == "quadrotor":
        p.setdefault("rig", "roll")
        p.setdefault("input_mode", "motors")
    return make_block(kind, "plant", p, where="emulated rig")


def vehicle_delay(block, *, fusion_rate_hz: float = 100.0, baud: int = 115200) -> float:
    """ESC-to-plant delay [s] that reproduces the vehicle's measured delay for the rig axis.

    The paper's 60 ms (Sec. 3.1.5) runs from the command to the response onset *seen by the
    IMU*, so it includes the sensing path.  The emulated BNO055 adds that path itself: on average
    half a fusion period of hold (5 ms at 100 Hz) plus the 30 bytes of a burst read on the wire
    (2.6 ms at 115200 baud).  The rig therefore delays the commands by the vehicle's delay minus
    that sensing latency, so the whole loop has the measured delay (0 for free flight or a plant
    without a vehicle).
    """
    vehicle, rig = getattr(block, "vehicle", None), getattr(block, "rig", None)
    if vehicle is None or rig not in ("roll", "pitch", "yaw", "altitude"):
        return 0.0
    sensing = 0.5 / fusion_rate_hz + (4 + 2 + B.BURST_LEN) * 10.0 / baud
    return max(0.0, float(getattr(vehicle.delay_s, rig)) - sensing)


def run_rig(*, can: str = "pty", serial: str = "pty", baud: int = 115200, plant: str = "quadrotor",
            plant_params: dict | None = None, faults: list[str] = (), log_path=None,
            esc_timeout_s: float = 0.1, duration_s: float | None = None, realtime: bool = True,
            command_delay_s: float | None = None, mapping: B.ImuMapping | None = None,
            liveness_fd: int | None = None, out=sys.stdout) -> None:
    """Open the ports, print their paths as one JSON line, run until stopped (or, with
    ``liveness_fd``, until that pipe's writer has gone)."""
    fault_list = [Fault.parse(f) for f in faults]
    block = make_plant(plant, plant_params)
    can_port = open_port(can, 115200)
    ser_port = open_port(serial, baud)
    if command_delay_s is None:
        command_delay_s = vehicle_delay(block, baud=baud)
    rig = Rig(can_port, ser_port, block, baud=baud, esc_timeout_s=esc_timeout_s, faults=fault_list,
              log_path=log_path, command_delay_s=command_delay_s, mapping=mapping, liveness_fd=liveness_fd)

    def _stop(signum, frame):
        rig.running = False
        rig.stop_reason = signal.Signals(signum).name

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    # a device answers on time whatever the host's load: real-time priority when permitted
    saved = current_scheduling()
    rt_notes = try_realtime(priority=40) if realtime else ["real-time priority not requested"]
    info = {"can": {"interface": "slcan", "channel": can_port.path}, "serial": ser_port.path,
            "baud": baud, "pid": os.getpid(), "esc_timeout_s": esc_timeout_s,
            "command_delay_s": command_delay_s,
            "faults": [f"{f.kind}@{'start' if f.at_s is None else format(f.at_s, 'g')}"
                       + (f":{f.param}" if f.param else "") for f in fault_list],
            "realtime": not rt_notes, "notes": rt_notes}
    out.write(json.dumps(info) + "\n")
    out.flush()
    try:
        rig.run(duration_s)
    finally:
        restore_scheduling(saved)  # shut down (and anything that hangs there) at normal priority
        rig.close()
