r"""Lawicel (slcan) ASCII codec for the *adapter* side of a serial-line CAN link.

Usage: ``SlcanParser().feed(b"O\rT1004060A2C0C8\r")`` gives ``["O", SlcanFrame(...)]``;
``encode_frame(0x1004060A, b"\xc0\xc8")`` is the line of a frame the adapter received.

The bench's CAN link uses python-can's ``slcan`` interface, which speaks to a USB-CAN adapter in
Lawicel ASCII.  The emulated rig plays that adapter on the other end of a pty pair, so it needs the
adapter side: parse the host's lines (``T<8 hex id><dlc><data>\\r`` extended frames,
``t<3 hex id>...`` standard, ``O``/``C``/``S6`` commands) and write received frames back in the
same format.  No ``vcan`` kernel module exists on this machine; on a real host the same session
runs on socketcan by changing one YAML line.

The parser resynchronises after garbage: a line that does not parse is counted in ``errors`` and,
if a valid frame ends the line (garbage without a carriage return before it), that frame is still
found, because the frame is searched from the right (hex digits never contain the frame-type
letters ``T t R r``).
"""

from __future__ import annotations

from dataclasses import dataclass

#: longest line kept while waiting for a terminator (a 'T' frame is 1+8+1+16 = 26 characters)
MAX_LINE = 64
_HEX = frozenset(b"0123456789abcdefABCDEF")


@dataclass(frozen=True)
class SlcanFrame:
    """A classic CAN frame parsed from a Lawicel line."""

    arbitration_id: int
    data: bytes
    extended: bool
    remote: bool = False


def encode_frame(arbitration_id: int, data: bytes, *, extended: bool = True) -> bytes:
    """Lawicel line for a data frame (``T1004060A8E80F...\\r``)."""
    if len(data) > 8:
        raise ValueError(f"classic CAN frame: expected at most 8 data bytes, got {len(data)}")
    if extended:
        return b"T%08X%d%s\r" % (arbitration_id & 0x1FFFFFFF, len(data), bytes(data).hex().upper().encode())
    return b"t%03X%d%s\r" % (arbitration_id & 0x7FF, len(data), bytes(data).hex().upper().encode())


def _parse_exact(line: bytes) -> SlcanFrame | None:
    """Parse ``line`` (no terminator) if it is exactly one frame, else ``None``."""
    if not line:
        return None
    kind = line[0:1]
    if kind in (b"T", b"R"):
        id_len, extended = 8, True
    elif kind in (b"t", b"r"):
        id_len, extended = 3, False
    else:
        return None
    remote = kind in (b"R", b"r")
    head = 1 + id_len + 1
    if len(line) < head or not all(c in _HEX for c in line[1:1 + id_len]):
        return None
    dlc_c = line[1 + id_len]
    if not 0x30 <= dlc_c <= 0x38:
        return None
    dlc = dlc_c - 0x30
    body = line[head:]
    if remote:
        if body:
            return None
        data = b""
    else:
        if len(body) != 2 * dlc or not all(c in _HEX for c in body):
            return None
        data = bytes.fromhex(body.decode("ascii"))
    can_id = int(line[1:1 + id_len], 16)
    if extended and can_id > 0x1FFFFFFF:
        return None
    return SlcanFrame(can_id, data, extended, remote)


def parse_line(line: bytes) -> SlcanFrame | None:
    """The frame that ends ``line`` (garbage before it is tolerated), or ``None``."""
    frame = _parse_exact(line)
    if frame is not None:
        return frame
    for i in range(len(line) - 1, 0, -1):  # from the right: the real frame's type letter first
        if line[i] in b"TtRr":
            frame = _parse_exact(line[i:])
            if frame is not None:
                return frame
    return None


class SlcanParser:
    """Incremental adapter-side parser: bytes in, frames and commands out.

    Attributes
    ----------
    errors : int
        Lines that were neither a frame nor a known command (garbage, truncation, overlong).
    """

    #: single-letter host commands a Lawicel adapter acknowledges with ``\\r``
    COMMANDS = frozenset(b"OCLSsVNFZMm")

    def __init__(self):
        self._buf = bytearray()
        self.errors = 0

    def feed(self, data: bytes) -> list[SlcanFrame | str]:
        """Consume ``data``; return the frames (:class:`SlcanFrame`) and commands (``str``) completed."""
        out: list[SlcanFrame | str] = []
        for byte in data:
            if byte in (0x0D, 0x07):  # CR ends a line; BEL is an adapter's error reply
                line = bytes(self._buf)
                self._buf.clear()
                if not line:
                    continue
                frame = _parse_exact(line)
                if frame is not None:
                    out.append(frame)
                elif line[0] in self.COMMANDS and len(line) <= 8 and line.isascii() and line.isalnum():
                    out.append(line.decode("ascii"))
                else:
                    self.errors += 1  # garbage on this line; a frame may still end it
                    frame = parse_line(line)
                    if frame is not None:
                        out.append(frame)
            else:
                self._buf.append(byte)
                if len(self._buf) > MAX_LINE:
                    # keep the tail: a frame may start inside an overlong garbage run
                    del self._buf[:-MAX_LINE // 2]
                    self.errors += 1
        return out
