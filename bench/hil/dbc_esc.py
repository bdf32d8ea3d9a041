"""DBC-defined ESC protocol through cantools, for ESCs that are not DroneCAN.

Usage: ``codec = DbcEscCodec()`` (the bench's reference layout) or ``DbcEscCodec("my_esc.dbc",
command_message="CMD")``; then ``codec.raw_command([4000] * 4)`` and ``codec.feed(can_id, data)``.

Many CAN ESCs (and the bench's own frames) are described by a DBC file: byte-aligned signals with
a scale and offset.  DroneCAN cannot be described this way (bit-streamed fields, node id in the
CAN id), hence two implementations of :class:`bench.hil.esc_codec.EscCodec`:
``raw_command(values)`` gives frames, ``feed(can_id, data, t_ns)`` returns an
:class:`~bench.hil.esc_codec.EscStatus` or ``None``.  The DBC protocol has no node heartbeat
(``node_status`` keeps the contract's default: no frames).

:data:`DEFAULT_DBC` is the bench's reference layout (ours): one command frame with four 16-bit
commands 0..8191 (the same scale as a DroneCAN RawCommand) and one status frame per ESC.  A case
can point ``dbc:`` at another file and name its command message, command signals and status
messages.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from bench.errors import ConfigError
from bench.hil.esc_codec import EscCodec, EscStatus, Frame

DEFAULT_DBC = """VERSION ""

NS_ :

BS_:

BU_: BENCH ESC

BO_ 2147483904 ESC_CMD: 8 BENCH
 SG_ CMD_1 : 0|16@1+ (1,0) [0|8191] "" ESC
 SG_ CMD_2 : 16|16@1+ (1,0) [0|8191] "" ESC
 SG_ CMD_3 : 32|16@1+ (1,0) [0|8191] "" ESC
 SG_ CMD_4 : 48|16@1+ (1,0) [0|8191] "" ESC

BO_ 2147484160 ESC_STATUS: 8 ESC
 SG_ ESC_INDEX : 0|8@1+ (1,0) [0|255] "" BENCH
 SG_ RPM : 8|24@1- (1,0) [-8388608|8388607] "rpm" BENCH
 SG_ VOLTAGE : 32|16@1+ (0.001,0) [0|65.535] "V" BENCH
 SG_ CURRENT : 48|16@1- (0.01,0) [-327.68|327.67] "A" BENCH
"""
# ids: 0x80000100 / 0x80000200 = extended ids 0x100 and 0x200 (bit 31 marks extended in DBC)


class DbcEscCodec(EscCodec):
    """Encode commands / decode status with a DBC database.

    Parameters
    ----------
    dbc : str or Path, optional
        DBC file; default :data:`DEFAULT_DBC`.
    command_message, command_signals, status_message : str
        Names in the DBC.  ``command_signals`` are in ESC order.
    """

    def __init__(self, dbc: str | Path | None = None, *, command_message: str = "ESC_CMD",
                 command_signals: Sequence[str] = ("CMD_1", "CMD_2", "CMD_3", "CMD_4"),
                 status_message: str = "ESC_STATUS"):
        import cantools

        super().__init__()
        try:
            if dbc is None:
                self.db = cantools.database.load_string(DEFAULT_DBC, database_format="dbc")
            else:
                self.db = cantools.database.load_file(str(dbc), database_format="dbc")
        except (OSError, cantools.database.UnsupportedDatabaseFormatError) as exc:
            raise ConfigError(f"DBC {dbc}: cannot load: {exc}") from None
        try:
            self.cmd_msg = self.db.get_message_by_name(command_message)
            self.status_msg = self.db.get_message_by_name(status_message)
        except KeyError as exc:
            raise ConfigError(f"DBC {dbc or 'built-in'}: no message {exc}; messages: "
                              f"{', '.join(m.name for m in self.db.messages)}") from None
        names = {s.name for s in self.cmd_msg.signals}
        for s in command_signals:
            if s not in names:
                raise ConfigError(f"DBC message {command_message}: no signal {s!r}; "
                                  f"signals: {', '.join(sorted(names))}")
        self.command_signals = tuple(command_signals)
        #: the command frame's id kind (the CAN link sends it so)
        self.extended = bool(self.cmd_msg.is_extended_frame)

    def raw_command(self, cmd: Sequence[int]) -> list[Frame]:
        """One frame with the commands (values beyond the listed signals are an error)."""
        if len(cmd) != len(self.command_signals):
            raise ValueError(f"DBC ESC command: expected {len(self.command_signals)} values, got {len(cmd)}")
        values = {s.name: 0 for s in self.cmd_msg.signals}
        values.update({name: int(v) for name, v in zip(self.command_signals, cmd)})
        return [(self.cmd_msg.frame_id, bytes(self.cmd_msg.encode(values)))]

    def feed(self, can_id: int, data: bytes, t_ns: int = 0) -> EscStatus | None:
        """Decode a status frame; other ids give ``None``; malformed frames are counted."""
        if can_id != self.status_msg.frame_id:
            return None
        try:
            v = self.status_msg.decode(bytes(data))
        except Exception:  # noqa: BLE001 - cantools raises several types on short/bad frames
            self.errors += 1
            return None
        return EscStatus(0, int(v.get("ESC_INDEX", 0)), 0, float(v.get("VOLTAGE", 0.0)),
                         float(v.get("CURRENT", 0.0)), float(v.get("TEMPERATURE", 0.0)),
                         int(v.get("RPM", 0)), 0, t_ns)

    def esc_status(self, *, esc_index: int, rpm: int, voltage_v: float = 16.0, current_a: float = 0.0,
                   temperature_k: float = 300.0) -> list[Frame]:
        """Status frame (used by tests and an emulated DBC ESC; the default layout has no temperature)."""
        data = self.status_msg.encode({"ESC_INDEX": esc_index, "RPM": rpm, "VOLTAGE": voltage_v,
                                       "CURRENT": current_a})
        return [(self.status_msg.frame_id, bytes(data))]
