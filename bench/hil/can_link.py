"""CAN link: a thin wrapper over any python-can bus, with counters and a raw-frame hook.

The interface is chosen in YAML (``interface: slcan``, ``channel: /dev/pts/3``; ``socketcan`` /
``can0`` on a real Linux host, ``pcan``, ``gs_usb`` ...): everything after ``interface`` and
``channel`` is passed to :class:`can.Bus` unchanged, so any python-can option works.

The in-memory twin for unit tests is python-can's own ``virtual`` interface
(:meth:`CanLink.memory_pair`): same process, no arbitration.

Why a wrapper at all: the bench needs (1) a send that never raises into the real-time loop but
reports ``can_error`` to the watchdog, (2) counters for the session summary, and (3) a hook that
sees every raw frame in both directions for the MCAP log (docs/design.md: raw frames recorded by
default in HIL sessions).
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable

import can

from bench.errors import ConfigError, HardwareError

#: ``hook(direction, t_ns, arbitration_id, data)``; direction is ``"tx"`` or ``"rx"``,
#: t_ns the monotonic clock [ns] (``time.monotonic_ns``)
FrameHook = Callable[[str, int, int, bytes], None]

_pair_ids = itertools.count()

#: python-can's slcan waits 2 s after opening the port by default (for USB adapters that reset
#: on open); a pty or a CANable does not need it, so the bench defaults to 0 (``ours``)
_SLCAN_DEFAULTS = {"sleep_after_open": 0.0}


class CanLink:
    """One CAN bus endpoint.

    Parameters
    ----------
    bus : can.BusABC
        An open python-can bus (the link owns it and shuts it down on :meth:`close`).
    hook : FrameHook, optional
        Called with every frame sent or received (raw-frame recording).
    """

    def __init__(self, bus: can.BusABC, *, hook: FrameHook | None = None, description: str = ""):
        self.bus = bus
        self.hook = hook
        self.description = description or str(getattr(bus, "channel_info", "can"))
        self.sent = 0
        self.received = 0
        self.send_errors = 0
        self.recv_errors = 0
        #: last send error as text (for the failsafe reason detail)
        self.last_error: str | None = None
        #: default send timeout [s]: a bus that cannot take a frame for this long is an error
        self.send_timeout_s = 0.05
        self._lock = threading.Lock()  # python-can buses are not thread-safe for send

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def open(cls, interface: str, channel: str | int | None = None, *, hook: FrameHook | None = None,
             **options) -> "CanLink":
        """Open ``interface`` on ``channel`` with python-can.

        Raises
        ------
        HardwareError
            The interface is unknown or the device cannot be opened (one line, with the device).
        """
        if interface == "slcan":
            options = {**_SLCAN_DEFAULTS, **options}
        try:
            bus = can.Bus(interface=interface, channel=channel, **options)
        except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
            raise HardwareError(f"CAN {interface} {channel}: cannot open: {exc}") from None
        except Exception as exc:  # python-can raises plain Exceptions from some backends
            raise HardwareError(f"CAN {interface} {channel}: cannot open: {exc}") from None
        return cls(bus, hook=hook, description=f"{interface}:{channel}")

    @classmethod
    def memory_pair(cls) -> tuple["CanLink", "CanLink"]:
        """Two links on a private in-memory bus (python-can ``virtual``): the unit-test twin."""
        channel = f"bench-memory-{next(_pair_ids)}-{id(cls)}"
        a = can.Bus(interface="virtual", channel=channel, preserve_timestamps=False)
        b = can.Bus(interface="virtual", channel=channel, preserve_timestamps=False)
        return cls(a, description=f"memory:{channel}:a"), cls(b, description=f"memory:{channel}:b")

    # -- I/O ---------------------------------------------------------------------------------
    def send(self, arbitration_id: int, data: bytes, *, extended: bool = True,
             timeout: float | None = None) -> bool:
        """Send one frame; never raises on a bus error.

        Returns
        -------
        bool
            False when the bus refused the frame (counted in ``send_errors``; the watchdog turns
            it into ``can_error``).
        """
        msg = can.Message(arbitration_id=arbitration_id, data=bytes(data), is_extended_id=extended)
        try:
            with self._lock:
                self.bus.send(msg, timeout=self.send_timeout_s if timeout is None else timeout)
        except (can.CanError, OSError, ValueError, AttributeError) as exc:  # AttributeError: closed
            self.send_errors += 1
            cause = f" ({type(exc.__cause__).__name__}: {exc.__cause__})" if exc.__cause__ else ""
            self.last_error = f"{type(exc).__name__}: {exc}{cause}"
            return False
        self.sent += 1
        if self.hook is not None:
            self.hook("tx", time.monotonic_ns(), arbitration_id, bytes(data))
        return True

    def recv(self, timeout: float | None = 0.0) -> can.Message | None:
        """Next received frame or ``None`` after ``timeout`` [s]; malformed input is counted, not raised."""
        try:
            msg = self.bus.recv(timeout=timeout)
        except (can.CanError, OSError) as exc:
            self.recv_errors += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
            return None
        except (ValueError, IndexError):
            # python-can's slcan parser raises on a garbled line (int("zz", 16)); skip the line
            self.recv_errors += 1
            return None
        if msg is None:
            return None
        if msg.is_error_frame:
            self.recv_errors += 1
            return None
        self.received += 1
        if self.hook is not None:
            self.hook("rx", time.monotonic_ns(), msg.arbitration_id, bytes(msg.data))
        return msg

    def close(self) -> None:
        """Shut the bus down (idempotent)."""
        bus, self.bus = self.bus, None
        if bus is not None:
            try:
                bus.shutdown()
            except Exception:  # closing a dead device must not mask the session's real outcome
                pass

    def stats(self) -> dict:
        """Counters for the session summary."""
        return {"link": self.description, "sent": self.sent, "received": self.received,
                "send_errors": self.send_errors, "recv_errors": self.recv_errors}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_can(config: dict, *, hook: FrameHook | None = None) -> CanLink:
    """Open a link from a YAML mapping ``{interface: ..., channel: ..., <python-can options>}``."""
    cfg = dict(config)
    try:
        interface = cfg.pop("interface")
    except KeyError:
        raise ConfigError("CAN link: missing key 'interface' (e.g. slcan, socketcan, virtual)") from None
    channel = cfg.pop("channel", None)
    return CanLink.open(interface, channel, hook=hook, **cfg)
