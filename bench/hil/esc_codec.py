"""The ESC protocol contract: what a codec between motor commands and CAN frames must provide.

A HIL session talks to its ESCs through one :class:`EscCodec`: the bridge asks it for the frames of
a motor command and feeds it every received frame; the codec keeps the protocol's state (transfer
ids, multi-frame reassembly) and does no I/O.  Two implement it: DroneCAN
(:class:`bench.hil.dronecan_esc.DroneCanCodec`) and DBC-described ESCs
(:class:`bench.hil.dbc_esc.DbcEscCodec`)::

    codec = DroneCanCodec(node_id=100)
    for can_id, data in codec.raw_command([4000, 4000, 4000, 4000]):
        link.send(can_id, data, extended=codec.extended)
    status = codec.feed(msg.arbitration_id, bytes(msg.data), t_ns)   # EscStatus, EscHeartbeat or None

A new protocol subclasses :class:`EscCodec`.

**Must implement**

* :meth:`EscCodec.raw_command` -- frames ``(can_id, data)`` of one command, values 0..8191 per
  RawCommand index (M* scaled as ``round(8191 M*)``; see :func:`bench.hil.dronecan_esc.command_value`).
* :meth:`EscCodec.feed` -- consume one received frame; an :class:`EscStatus` (or an
  :class:`EscHeartbeat`, a Status known to be intact but not unpacked) when one completes, else
  ``None``.  Malformed input is counted in :attr:`EscCodec.errors`, never raised.

**May implement** (the defaults do what a protocol without the feature needs)

* :meth:`EscCodec.node_status` -- the bench's own heartbeat frames, sent at 1 Hz (default: none;
  DroneCAN nodes announce themselves with NodeStatus 341).
* :meth:`EscCodec.esc_status` -- encode an ESC's Status (emulated ESCs and tests; default: not
  supported).
* :attr:`EscCodec.extended` -- whether the command frames use 29-bit ids (default ``True``).

Decisions
---------
An abstract base class with defaults, as python-can's ``BusABC`` does, rather than a
``typing.Protocol``: the "may" methods need a default behaviour, and the bridge then calls every
method unconditionally instead of probing the codec with ``hasattr``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

#: ``(arbitration_id, data)`` of one CAN frame
Frame = tuple[int, bytes]


@dataclass(frozen=True)
class EscStatus:
    """One ESC Status (DroneCAN ``uavcan.equipment.esc.Status`` 1034, or a DBC status frame).

    Units: volts, amperes, kelvin, rpm; ``t_ns`` is the monotonic receive time [ns].
    """

    node_id: int
    esc_index: int
    error_count: int
    voltage_v: float
    current_a: float
    temperature_k: float
    rpm: int
    power_rating_pct: int
    t_ns: int = 0


@dataclass(frozen=True)
class EscHeartbeat:
    """A complete, CRC-checked Status transfer from an ESC already decoded once (fast path: the
    watchdog needs to know the ESC is alive, not every field)."""

    node_id: int
    esc_index: int
    t_ns: int = 0


class EscCodec(ABC):
    """Encoder/decoder state of one ESC protocol (no I/O); see the module docstring."""

    #: the command frames use 29-bit (extended) ids
    extended: bool = True

    def __init__(self) -> None:
        #: malformed frames seen by :meth:`feed` (bad tail, CRC, undecodable payload ...)
        self.errors = 0

    @abstractmethod
    def raw_command(self, cmd: Sequence[int]) -> list[Frame]:
        """Frames of one command; ``cmd[i]`` (0..8191) is for RawCommand index i."""

    @abstractmethod
    def feed(self, can_id: int, data: bytes, t_ns: int = 0) -> EscStatus | EscHeartbeat | None:
        """Consume one received frame; the ESC Status it completes, else ``None``."""

    def node_status(self, uptime_s: int) -> list[Frame]:
        """The bench's heartbeat frames (sent at 1 Hz); none unless the protocol has one."""
        return []

    def esc_status(self, *, esc_index: int, rpm: int, voltage_v: float = 16.0, current_a: float = 0.0,
                   temperature_k: float = 300.0) -> list[Frame]:
        """Frames of an ESC's Status (emulated ESCs and tests)."""
        raise NotImplementedError(f"{type(self).__name__} cannot encode an ESC Status")
