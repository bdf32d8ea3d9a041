"""Emulated devices of the rig: a DroneCAN ESC set, a BNO055 and fault injection (no I/O here).

Usage::

    esc = EmulatedEsc(n=4, timeout_s=0.1)
    esc.on_frame(can_id, data, now)        # a RawCommand from the bench; now [s]
    esc.m_cmd()                            # the plant's motor commands M_cmd
    imu = EmulatedBno055()
    reply = imu.handle(request, now)       # the bytes the chip answers

The rig process (:mod:`bench.hil.emulator`) feeds them bytes and frames and asks them what to send;
keeping them free of I/O makes them testable on their own and reusable in front of a real flight
controller.

ESC (:class:`EmulatedEsc`): decodes RawCommand (1030) from any node, maps each motor to its
command index, answers with Status (1034, one node per ESC) at ``status_rate_hz`` and NodeStatus
at 1 Hz, and stops a motor when no command has arrived for ``timeout_s`` (100 ms: the real ESC's
command timeout, the only protection against a SIGKILLed bench).

BNO055 (:class:`EmulatedBno055`): a page-0 register file answering the UART protocol; the data
registers hold the plant's state, refreshed at the fusion rate (100 Hz) and held in between; a
mode change makes the fusion MCU busy for ~10 ms, during which reads answer ``EE 07`` (bus
overrun), as the real chip does.
"""

from __future__ import annotations

import json
import math
import random
from dataclasses import dataclass

from bench.errors import ConfigError
from bench.hil import bno055 as B
from bench.hil.dronecan_esc import RAW_COMMAND_MAX, DroneCanCodec, RawCommandMsg

FAULT_KINDS = ("imu_silent", "garbage", "can_drop", "esc_status_stop", "latency", "can_close", "overrun")


@dataclass
class Fault:
    """``kind@T[:param]``: ``kind`` starts ``at_s`` seconds after the first non-zero motor command
    (``kind@start``: from the rig's start, e.g. to fail a pre-flight).

    kinds: ``imu_silent`` (the IMU stops answering), ``garbage[:noise|prefix]`` (responses replaced
    by random bytes, or random bytes before each response), ``can_drop[:p]`` (CAN frames dropped in
    both directions with probability p, default 1), ``esc_status_stop`` (the ESCs stop sending
    Status), ``latency[:s]`` (IMU responses and ESC status delayed by s, default 0.05 s),
    ``can_close`` (the CAN adapter disappears: a cable pull), ``overrun[:p]`` (reads answer EE 07
    with probability p).
    """

    kind: str
    at_s: float | None = 0.0  # None: from the start
    param: str | None = None
    active: bool = False

    @classmethod
    def parse(cls, text: str) -> "Fault":
        """A fault from its command-line form ``kind@T[:param]`` (ConfigError naming it when malformed)."""
        kind, _, rest = text.partition("@")
        at, _, param = rest.partition(":")
        if kind not in FAULT_KINDS:
            raise ConfigError(f"fault {text!r}: expected one of {', '.join(FAULT_KINDS)}, got {kind!r}")
        try:
            at_s = None if at == "start" else float(at) if at else 0.0
        except ValueError:
            raise ConfigError(f"fault {text!r}: expected kind@SECONDS[:param], got time {at!r}") from None
        if kind in ("can_drop", "latency", "overrun") and param:
            try:
                float(param)
            except ValueError:
                raise ConfigError(f"fault {text!r}: expected a number after ':', got {param!r}") from None
        if kind == "garbage" and param not in (None, "", "noise", "prefix"):
            raise ConfigError(f"fault {text!r}: garbage mode expected noise or prefix, got {param!r}")
        return cls(kind, at_s, param or None, active=at_s is None)

    def number(self, default: float) -> float:
        """The fault's numeric parameter, or ``default`` when it has none."""
        return float(self.param) if self.param else default


class Faults:
    """The set of faults of a rig, activated relative to the first non-zero command."""

    def __init__(self, faults: list[Fault], *, seed: int = 0, log=None):
        self.faults = list(faults)
        if log:
            for f in self.faults:
                if f.active:
                    log("fault", kind=f.kind, param=f.param, at="start")
        self.rng = random.Random(seed)
        self.flight_t0: float | None = None
        self.log = log

    def update(self, now: float) -> None:
        """Activate the faults whose time has come (``now`` [s] on the rig's clock)."""
        if self.flight_t0 is None:
            return
        for f in self.faults:
            if not f.active and f.at_s is not None and now - self.flight_t0 >= f.at_s:
                f.active = True
                if self.log:
                    self.log("fault", kind=f.kind, param=f.param)

    def get(self, kind: str) -> Fault | None:
        """The active fault of ``kind``, or ``None``."""
        for f in self.faults:
            if f.active and f.kind == kind:
                return f
        return None

    def drop_can(self) -> bool:
        """Whether to drop the next CAN frame (an active ``can_drop`` with its probability)."""
        f = self.get("can_drop")
        return f is not None and self.rng.random() < f.number(1.0)


class EmulatedEsc:
    """Four (or n) DroneCAN ESCs on one bus.

    Parameters
    ----------
    n : int
        Number of ESCs; ESC i is node ``node_base + i`` with ``esc_index`` i.
    motor_index : sequence of int
        RawCommand array index driving motor 1..n (default 0..n-1).
    timeout_s : float
        Command timeout [s]: no RawCommand for this long -> motor command 0.
    """

    def __init__(self, n: int = 4, *, node_base: int = 20, motor_index=None, timeout_s: float = 0.1,
                 status_rate_hz: float = 50.0, speed_gain_rad_s: float = 756.6, log=None):
        self.n = n
        self.motor_index = list(motor_index) if motor_index is not None else list(range(n))
        self.timeout_s = timeout_s
        self.status_period = 1.0 / status_rate_hz
        self.speed_gain = speed_gain_rad_s
        self.codecs = [DroneCanCodec(node_id=node_base + i, status_priority=20) for i in range(n)]
        self.rx = DroneCanCodec(node_id=node_base + n)  # decoder state only
        self.raw = [0] * n  # last RawCommand value per motor
        self.last_cmd_t: float | None = None
        self.first_nonzero_t: float | None = None
        self.timed_out = False
        self.commands = 0
        self.nonzero_commands = 0
        self._next_status = 0.0
        self._next_node_status = 0.0
        self._t_start: float | None = None
        self.log = log

    def on_frame(self, can_id: int, data: bytes, now: float) -> None:
        """Take a received frame at ``now`` [s]: a RawCommand sets the motors' commands."""
        msg = self.rx.feed(can_id, data, int(now * 1e9))
        if not isinstance(msg, RawCommandMsg):
            return
        cmd = msg.cmd
        raw = [max(0, cmd[i]) if i < len(cmd) else 0 for i in self.motor_index]
        self.commands += 1
        nonzero = any(raw)
        if nonzero:
            self.nonzero_commands += 1
            if self.first_nonzero_t is None:
                self.first_nonzero_t = now
        if self.log and (nonzero or any(self.raw) or self.commands == 1 or self.timed_out):
            self.log("cmd", cmd=list(cmd), node=msg.node_id)
        self.raw = raw
        self.last_cmd_t = now
        self.timed_out = False

    def check_timeout(self, now: float) -> None:
        """Stop every motor once no command has arrived for ``timeout_s`` (logged once)."""
        if self.last_cmd_t is not None and not self.timed_out and now - self.last_cmd_t > self.timeout_s:
            self.timed_out = True
            was = list(self.raw)
            self.raw = [0] * self.n
            if self.log:
                self.log("esc_timeout", last_cmd_t=self.last_cmd_t, stopped=was,
                         after_s=now - self.last_cmd_t)

    def m_cmd(self) -> list[float]:
        """Plant motor commands M_cmd = (raw/8191)^2 (M* = sqrt(M_cmd), docs/design.md)."""
        return [(r / RAW_COMMAND_MAX) ** 2 for r in self.raw]

    def due_frames(self, now: float) -> list[tuple[int, bytes]]:
        """Status frames due at ``now`` (status rate) and NodeStatus at 1 Hz."""
        out: list[tuple[int, bytes]] = []
        if self._t_start is None:
            self._t_start = now
        if now >= self._next_status:
            self._next_status = max(self._next_status + self.status_period, now)
            for i, codec in enumerate(self.codecs):
                m_star = self.raw[i] / RAW_COMMAND_MAX
                rpm = int(self.speed_gain * m_star * 60 / (2 * math.pi))
                out += codec.esc_status(esc_index=i, rpm=rpm, voltage_v=16.0,
                                        current_a=20.0 * m_star ** 2, temperature_k=300.0)
        if now >= self._next_node_status:
            self._next_node_status = max(self._next_node_status + 1.0, now)
            for codec in self.codecs:
                out += codec.node_status(int(now - self._t_start))
        return out


class EmulatedBno055:
    """BNO055 register file and UART request handler.

    Parameters
    ----------
    mapping : ImuMapping
        The same mapping the bench uses; the device encodes the plant state through its inverse.
    fusion_rate_hz : float
        Data registers refresh rate (100 Hz in NDOF).
    """

    BUSY_AFTER_MODE_S = 0.010

    def __init__(self, mapping: B.ImuMapping | None = None, *, fusion_rate_hz: float = 100.0):
        self.mapping = mapping or B.ImuMapping()
        self.regs = bytearray(0x80)
        self.regs[B.CHIP_ID] = B.CHIP_ID_VALUE
        self.regs[0x01], self.regs[0x02], self.regs[0x03] = 0xFB, 0x32, 0x0F  # ACC, MAG, GYR ids
        self.regs[B.SYS_STATUS] = 0x00
        self.regs[B.OPR_MODE] = B.MODE_CONFIG
        self.fusion_period = 1.0 / fusion_rate_hz
        self._next_fusion = 0.0
        self.busy_until = 0.0
        self.parser = B.RequestParser()
        self.reads = self.writes = 0

    @property
    def mode(self) -> int:
        """The operating mode (``OPR_MODE`` register, low nibble)."""
        return self.regs[B.OPR_MODE] & 0x0F

    def update(self, now: float, state: dict) -> None:
        """Refresh the data registers from the plant (``phi, theta, psi, p, q, r, acc_x..z``) at
        the fusion rate."""
        if self.mode == B.MODE_CONFIG or now < self._next_fusion:
            return
        self._next_fusion = max(self._next_fusion + self.fusion_period, now)
        s = B.ImuSample(state["phi"], state["theta"], state["psi"], state["p"], state["q"], state["r"],
                        (state["acc_x"], state["acc_y"], state["acc_z"]))
        self.regs[B.BURST_REG:B.BURST_REG + B.BURST_LEN] = B.encode_burst(s, self.mapping,
                                                                        unit_sel=self.regs[B.UNIT_SEL])
        self.regs[B.SYS_STATUS] = 0x05  # sensor fusion algorithm running

    def handle(self, req: B.Request, now: float, *, overrun_p: float = 0.0, rng=None) -> bytes:
        """The response bytes to ``req``."""
        if req.op == B.OP_READ:
            self.reads += 1
            if now < self.busy_until or (overrun_p and rng is not None and rng.random() < overrun_p):
                return B.encode_status(B.BUS_OVERRUN)
            if req.reg + req.length > len(self.regs):
                return B.encode_status(0x04)
            return B.encode_data_response(bytes(self.regs[req.reg:req.reg + req.length]))
        self.writes += 1
        if req.reg < 0x07 or B.ACC_DATA <= req.reg <= B.SYS_ERR:
            return B.encode_status(0x05)  # read-only registers: write disabled
        if req.reg + req.length > len(self.regs):
            return B.encode_status(0x04)
        old_mode = self.mode
        self.regs[req.reg:req.reg + req.length] = req.data
        if req.reg <= B.OPR_MODE < req.reg + req.length and self.mode != old_mode:
            self.busy_until = now + self.BUSY_AFTER_MODE_S
            self._next_fusion = now + self.BUSY_AFTER_MODE_S
        if req.reg <= B.SYS_TRIGGER < req.reg + req.length and self.regs[B.SYS_TRIGGER] & 0x20:
            self.regs[B.OPR_MODE] = B.MODE_CONFIG  # reset
            self.regs[B.SYS_TRIGGER] = 0
            self.busy_until = now + 0.65
        return B.encode_status(B.WRITE_SUCCESS)


class JsonLog:
    """Append-only JSON-lines event log of the rig (what the ESC saw, faults, timeouts)."""

    def __init__(self, path=None, clock=None):
        self._f = open(path, "a", buffering=1, encoding="utf-8") if path else None
        self._clock = clock

    def __call__(self, event: str, **fields) -> None:
        if self._f is None:
            return
        rec = {"t": self._clock() if self._clock else None, "event": event, **fields}
        self._f.write(json.dumps(rec) + "\n")

    def close(self) -> None:
        """Close the log file (idempotent)."""
        if self._f is not None:
            self._f.close()
            self._f = None
