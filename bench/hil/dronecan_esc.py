"""DroneCAN (UAVCAN v0) ESC protocol, encoded and decoded with the ``dronecan`` package.

Usage::

    codec = DroneCanCodec(node_id=100)
    frames = codec.raw_command([command_value(0.5)] * 4)     # M* = 0.5 on every motor
    status = codec.feed(can_id, data, t_ns)                  # EscStatus when a transfer completes

Out: ``uavcan.equipment.esc.RawCommand`` (data type 1030, ``int14[<=20] cmd``) and the bench's own
``uavcan.protocol.NodeStatus`` (341) at 1 Hz.  In: ``uavcan.equipment.esc.Status`` (1034, three
frames with a transfer CRC) and other nodes' NodeStatus.

The ``dronecan`` package does the bit packing, the tail byte (start/end of transfer, toggle,
5-bit transfer id), the 29-bit id (priority | type id | service flag | source node) and the
multi-frame CRC.  What this module adds is the state a node must keep: one transfer id counter
per data type (mod 32), reassembly of multi-frame transfers per (CAN id, transfer id), and error
counting instead of exceptions.  ``dronecan``'s own ``TransferManager`` is not used: its
``remove_inactive_transfers`` deletes from the dict it iterates.  Its python-can driver is not used
either (receive timeout multiplied by 1000, pydronecan issue #77; frames stamped on return).

Command scaling (docs/design.md, eq. 7-8): a RawCommand value is ``round(8191 * M*_cmd)`` with
``M*_cmd = sqrt(M_cmd)``; quadrotors send only values >= 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from bench.hil.esc_codec import EscCodec, EscHeartbeat, EscStatus, Frame

RAW_COMMAND_ID = 1030
STATUS_ID = 1034
NODE_STATUS_ID = 341
RAW_COMMAND_MAX = 8191
#: at most this many partial transfers are kept (garbage must not grow memory)
_MAX_PARTIAL = 64


def _dronecan():
    import dronecan  # ~0.3 s to import its DSDL: only when a protocol object is built

    return dronecan


@dataclass(frozen=True)
class NodeStatusMsg:
    """One ``uavcan.protocol.NodeStatus`` (341) message."""

    node_id: int
    uptime_s: int
    health: int
    mode: int
    t_ns: int = 0


@dataclass(frozen=True)
class RawCommandMsg:
    """One ``uavcan.equipment.esc.RawCommand`` (1030) message (decoded by the emulated ESC)."""

    node_id: int
    cmd: tuple[int, ...]
    t_ns: int = 0


def command_value(m_star: float) -> int:
    """RawCommand value for the ESC command ``M*_cmd`` in [0, 1]: ``round(8191 * M*)``, clamped."""
    if not m_star > 0.0:  # also catches NaN: never spin on a non-finite command
        return 0
    return min(RAW_COMMAND_MAX, int(round(RAW_COMMAND_MAX * m_star)))


class DroneCanCodec(EscCodec):
    """A DroneCAN node's encoder/decoder state (no I/O): the :class:`~bench.hil.esc_codec.EscCodec`
    of DroneCAN ESCs.

    Parameters
    ----------
    node_id : int
        This node's id, 1..127 (the bench defaults to 100, ours).
    priority : int
        Transfer priority 0 (highest) .. 31 for RawCommand; 16 is the notes' worked example.
    """

    def __init__(self, *, node_id: int = 100, priority: int = 16, status_priority: int = 20,
                 decode_every: int = 1):
        if not 1 <= node_id <= 127:
            raise ValueError(f"DroneCAN node id: expected 1..127, got {node_id}")
        if not 0 <= priority <= 31:
            raise ValueError(f"DroneCAN priority: expected 0..31, got {priority}")
        super().__init__()
        self.node_id = node_id
        self.priority = priority
        self.status_priority = status_priority
        self._tid: dict[int, int] = {}
        self._partial: dict[tuple[int, int], list] = {}
        self._dc = _dronecan()
        #: unpack every n-th Status of a known ESC node in full; the others only CRC-check
        #: (dronecan's bit-level unpacking costs ~0.4 ms a transfer in Python)
        self.decode_every = max(1, int(decode_every))
        self._esc_of_node: dict[int, int] = {}
        self._seen: dict[int, int] = {}
        self._status_crc = self._dc.uavcan.equipment.esc.Status.base_crc  # noqa: SLF001
        #: (values, (can_id, data without the tail byte)) of the last single-frame RawCommand
        self._last_command: tuple | None = None

    # -- encoding ----------------------------------------------------------------------------
    def _frames(self, payload, priority: int, transfer_id: int | None = None) -> list[Frame]:
        dc = self._dc
        dtid = dc.get_dronecan_data_type(payload).default_dtid
        if transfer_id is None:
            transfer_id = self._tid.get(dtid, 0)
            self._tid[dtid] = (transfer_id + 1) & 0x1F
        tr = dc.transport.Transfer(transfer_id=transfer_id, source_node_id=self.node_id,
                                   payload=payload, transfer_priority=priority)
        return [(f.message_id, bytes(f.bytes)) for f in tr.to_frames()]

    def raw_command(self, cmd: Sequence[int], *, transfer_id: int | None = None) -> list[Frame]:
        """Frames ``(can_id, data)`` of one RawCommand; each value must be in [-8192, 8191].

        A single-frame command equal to the previous one reuses dronecan's encoding of it with
        the new transfer id in the tail byte (``SOT | EOT | tid``, toggle 0): dronecan's
        bit-level packing costs ~130 us in Python, and at loop rates above the IMU's 100 Hz most
        consecutive commands are equal (the controller's inputs are held between samples).
        """
        values = tuple(int(c) for c in cmd)
        for v in values:
            if not -8192 <= v <= RAW_COMMAND_MAX:
                raise ValueError(f"RawCommand value: expected -8192..8191, got {v}")
        if transfer_id is None:
            transfer_id = self._tid.get(RAW_COMMAND_ID, 0)
            self._tid[RAW_COMMAND_ID] = (transfer_id + 1) & 0x1F
        if self._last_command is not None and self._last_command[0] == values:
            can_id, body = self._last_command[1]
            return [(can_id, body + bytes((0xC0 | transfer_id,)))]
        msg = self._dc.uavcan.equipment.esc.RawCommand(cmd=list(values))
        frames = self._frames(msg, self.priority, transfer_id)
        if len(frames) == 1:
            can_id, data = frames[0]
            self._last_command = (values, (can_id, data[:-1]))
        return frames

    def node_status(self, uptime_s: int, *, health: int = 0, mode: int = 0) -> list[Frame]:
        """Frames of this node's NodeStatus (health 0 OK, mode 0 OPERATIONAL)."""
        msg = self._dc.uavcan.protocol.NodeStatus(uptime_sec=int(uptime_s), health=health, mode=mode,
                                                 sub_mode=0, vendor_specific_status_code=0)
        return self._frames(msg, self.status_priority)

    def esc_status(self, *, esc_index: int, rpm: int, voltage_v: float = 16.0, current_a: float = 0.0,
                   temperature_k: float = 300.0, error_count: int = 0,
                   power_rating_pct: int = 0) -> list[Frame]:
        """Frames of an ESC Status (used by the emulated ESC)."""
        msg = self._dc.uavcan.equipment.esc.Status(
            error_count=int(error_count), voltage=float(voltage_v), current=float(current_a),
            temperature=float(temperature_k), rpm=int(rpm), power_rating_pct=int(power_rating_pct),
            esc_index=int(esc_index))
        return self._frames(msg, self.status_priority)

    # -- decoding ----------------------------------------------------------------------------
    def feed(self, can_id: int, data: bytes, t_ns: int = 0):
        """Consume one received frame; return the decoded message when a transfer completes.

        Returns
        -------
        EscStatus, NodeStatusMsg, RawCommandMsg or None
            ``None`` while a transfer is incomplete, for other data types, and for malformed
            input (counted in ``errors``: bad tail flags, toggle, CRC, undecodable payload).
        """
        dc = self._dc
        if not data or can_id > 0x1FFFFFFF:
            self.errors += 1
            return None
        tail = data[-1]
        key = (can_id, tail & 0x1F)
        sot, eot = bool(tail & 0x80), bool(tail & 0x40)
        if sot:
            if len(self._partial) >= _MAX_PARTIAL and key not in self._partial:
                self._partial.pop(next(iter(self._partial)))
                self.errors += 1
            self._partial[key] = []
        elif key not in self._partial:
            self.errors += 1  # continuation without a start: lost frame or garbage
            return None
        frames = self._partial[key]
        frames.append(dc.transport.Frame(can_id, data, ts_monotonic=t_ns * 1e-9))
        if len(frames) > 40:  # longer than any message the bench knows: garbage
            del self._partial[key]
            self.errors += 1
            return None
        if not eot:
            return None
        del self._partial[key]
        if can_id & 0x80:  # service transfers are not part of the ESC protocol
            return None
        dtid = (can_id >> 8) & 0xFFFF
        if dtid not in (STATUS_ID, NODE_STATUS_ID, RAW_COMMAND_ID) or can_id & 0x7F == 0:
            return None
        node = can_id & 0x7F
        if dtid == STATUS_ID and self.decode_every > 1 and node in self._esc_of_node:
            n = self._seen[node] = self._seen.get(node, 0) + 1
            if n % self.decode_every:
                return self._heartbeat(frames, node, t_ns)
        tr = dc.transport.Transfer()
        try:
            tr.from_frames(frames)
            p = tr.payload
            if dtid == STATUS_ID:
                self._esc_of_node[tr.source_node_id] = int(p.esc_index)
                return EscStatus(tr.source_node_id, int(p.esc_index), int(p.error_count),
                                 float(p.voltage), float(p.current), float(p.temperature), int(p.rpm),
                                 int(p.power_rating_pct), t_ns)
            if dtid == NODE_STATUS_ID:
                return NodeStatusMsg(tr.source_node_id, int(p.uptime_sec), int(p.health), int(p.mode), t_ns)
            return RawCommandMsg(tr.source_node_id, tuple(int(c) for c in p.cmd), t_ns)
        except Exception:  # noqa: BLE001 - dronecan raises TransferError, IndexError, ValueError...
            self.errors += 1
            return None

    def _heartbeat(self, frames, node: int, t_ns: int) -> EscHeartbeat | None:
        """Check tail flags and the transfer CRC only."""
        from dronecan.transport import common

        toggle = 0
        for i, f in enumerate(frames):
            tail = f.bytes[-1]
            sot, eot = bool(tail & 0x80), bool(tail & 0x40)
            if (tail & 0x20) != toggle or sot != (i == 0) or eot != (i == len(frames) - 1):
                self.errors += 1
                return None
            toggle ^= 0x20
        payload = b"".join(bytes(f.bytes[:-1]) for f in frames)
        if len(frames) > 1:
            crc = common.crc16_from_bytes(payload[2:], initial=self._status_crc)
            if crc != payload[0] | (payload[1] << 8):
                self.errors += 1
                return None
        return EscHeartbeat(node, self._esc_of_node[node], t_ns)
