"""Serial link: pyserial by device path or URL, with counters, a raw-byte hook and an in-memory twin.

Usage: ``link = SerialLink.open("/dev/ttyUSB0", baudrate=115200)`` (any pyserial URL works:
``socket://host:port``, ``loop://``); in tests ``host, device = memory_serial_pair()``.

The protocol drivers (:mod:`bench.hil.bno055`) only use ``write``, ``read(n)``, ``in_waiting``
and ``reset_input_buffer``, the subset pyserial and the twin share.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from bench.errors import HardwareError

#: ``hook(direction, t_ns, data)``; direction ``"tx"`` (host to device) or ``"rx"``
ByteHook = Callable[[str, int, bytes], None]


class SerialLink:
    """One serial port.

    Parameters
    ----------
    port : serial.Serial-like
        An open pyserial port (or :class:`MemorySerial`); the link owns it.
    hook : ByteHook, optional
        Called with every chunk written or read (raw-byte recording).
    """

    def __init__(self, port, *, hook: ByteHook | None = None, description: str = ""):
        self.port = port
        self.hook = hook
        self.description = description or getattr(port, "port", None) or "serial"
        self.bytes_out = 0
        self.bytes_in = 0

    @classmethod
    def open(cls, url: str, *, baudrate: int = 115200, timeout: float = 0.01,
             hook: ByteHook | None = None) -> "SerialLink":
        """Open ``url`` (a device path or any pyserial URL) at ``baudrate`` 8N1.

        Raises
        ------
        HardwareError
            The port cannot be opened (one line naming it).
        """
        import serial

        try:
            port = serial.serial_for_url(url, baudrate=baudrate, timeout=timeout)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise HardwareError(f"serial {url}: cannot open: {exc}") from None
        return cls(port, hook=hook, description=url)

    @property
    def timeout(self) -> float | None:
        """The port's read timeout [s] (``None``: blocking)."""
        return self.port.timeout

    @timeout.setter
    def timeout(self, value: float | None) -> None:
        self.port.timeout = value

    def write(self, data: bytes) -> int:
        """Write ``data``; the bytes written.

        Raises
        ------
        HardwareError
            The port failed (one line, with the device)."""
        try:
            n = self.port.write(data)
        except OSError as exc:
            raise HardwareError(f"serial {self.description}: write failed: {exc}") from None
        self.bytes_out += len(data)
        if self.hook is not None:
            self.hook("tx", time.monotonic_ns(), bytes(data))
        return n

    def read(self, n: int = 1) -> bytes:
        """Up to ``n`` bytes, waiting at most the port timeout."""
        try:
            data = self.port.read(n)
        except OSError as exc:
            raise HardwareError(f"serial {self.description}: read failed: {exc}") from None
        if data:
            self.bytes_in += len(data)
            if self.hook is not None:
                self.hook("rx", time.monotonic_ns(), bytes(data))
        return data

    @property
    def in_waiting(self) -> int:
        """Bytes received and not read yet."""
        return self.port.in_waiting

    def reset_input_buffer(self) -> None:
        """Drop the bytes received and not read yet."""
        self.port.reset_input_buffer()

    def close(self) -> None:
        """Close the port (idempotent; errors of a dead device are ignored)."""
        port, self.port = self.port, None
        if port is not None:
            try:
                port.close()
            except Exception:  # closing a dead device must not mask the session's outcome
                pass

    def stats(self) -> dict:
        """Counters for the session summary: bytes out and in."""
        return {"link": self.description, "bytes_out": self.bytes_out, "bytes_in": self.bytes_in}


class MemorySerial:
    """One end of an in-memory byte pipe with pyserial's read/write/timeout semantics."""

    def __init__(self, rx: bytearray, tx: bytearray, cond: threading.Condition, timeout: float | None):
        self._rx, self._tx, self._cond = rx, tx, cond
        self.timeout = timeout
        self.port = "memory"
        self.closed = False

    def write(self, data: bytes) -> int:
        with self._cond:
            self._tx.extend(data)
            self._cond.notify_all()
        return len(data)

    def read(self, n: int = 1) -> bytes:
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        with self._cond:
            while len(self._rx) < n:
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    break
                self._cond.wait(remaining)
            out = bytes(self._rx[:n])
            del self._rx[:n]
            return out

    @property
    def in_waiting(self) -> int:
        with self._cond:
            return len(self._rx)

    def reset_input_buffer(self) -> None:
        with self._cond:
            self._rx.clear()

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.closed = True


def memory_serial_pair(timeout: float | None = 0.01) -> tuple[SerialLink, SerialLink]:
    """Two connected in-memory serial links (host end, device end): the unit-test twin."""
    a_to_b, b_to_a = bytearray(), bytearray()
    cond = threading.Condition()
    a = MemorySerial(b_to_a, a_to_b, cond, timeout)
    b = MemorySerial(a_to_b, b_to_a, cond, timeout)
    return SerialLink(a, description="memory:host"), SerialLink(b, description="memory:device")
