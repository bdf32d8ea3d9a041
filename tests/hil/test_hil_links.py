"""Links and their in-memory twins; python-can slcan over a pty pair against the adapter-side codec."""

import os
import tty

import pytest

from bench.errors import ConfigError, HardwareError
from bench.hil.can_link import CanLink, open_can
from bench.hil.serial_link import SerialLink, memory_serial_pair
from bench.hil.slcan import SlcanFrame, SlcanParser, encode_frame


def test_memory_can_pair_and_hook():
    a, b = CanLink.memory_pair()
    seen = []
    a.hook = lambda d, t, i, data: seen.append((d, i, data))
    b.hook = lambda d, t, i, data: seen.append(("b" + d, i, data))
    assert a.send(0x1004060A, b"\x01\x02")
    msg = b.recv(1.0)
    assert msg.arbitration_id == 0x1004060A and bytes(msg.data) == b"\x01\x02" and msg.is_extended_id
    assert seen == [("tx", 0x1004060A, b"\x01\x02"), ("brx", 0x1004060A, b"\x01\x02")]
    assert a.stats()["sent"] == 1 and b.stats()["received"] == 1
    a.close(), b.close()


def test_send_on_a_closed_bus_is_counted_not_raised():
    a, b = CanLink.memory_pair()
    a.bus.shutdown()
    assert a.send(0x10, b"") is False and a.send_errors == 1 and a.last_error
    b.close()


def test_open_errors_are_one_line():
    with pytest.raises(HardwareError, match="CAN slcan /nonexistent/tty: cannot open"):
        CanLink.open("slcan", "/nonexistent/tty")
    with pytest.raises(ConfigError, match="interface"):
        open_can({"channel": "can0"})
    with pytest.raises(HardwareError, match="serial /nonexistent/tty: cannot open"):
        SerialLink.open("/nonexistent/tty")


def test_memory_serial_pair_round_trip_and_timeout():
    host, dev = memory_serial_pair(timeout=0.01)
    seen = []
    host.hook = lambda d, t, data: seen.append((d, data))
    host.write(b"\xaa\x01\x00\x01")
    assert dev.in_waiting == 4 and dev.read(4) == b"\xaa\x01\x00\x01"
    dev.write(b"\xbb\x01\xa0")
    assert host.read(10) == b"\xbb\x01\xa0"  # returns what came within the timeout
    assert host.read(1) == b""
    assert seen == [("tx", b"\xaa\x01\x00\x01"), ("rx", b"\xbb\x01\xa0")]


def test_pyserial_url_loopback():
    link = SerialLink.open("loop://", timeout=0.01)
    link.write(b"abc")
    assert link.read(3) == b"abc" and link.stats()["bytes_in"] == 3
    link.close()


def test_python_can_slcan_over_a_pty_against_the_adapter_codec():
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    os.set_blocking(master, False)
    link = CanLink.open("slcan", os.ttyname(slave), bitrate=1_000_000)
    try:
        parser = SlcanParser()
        assert link.send(0x1004060A, bytes.fromhex("e80f407a03ffdfc5"))
        import time

        items = []
        t_end = time.monotonic() + 2
        while time.monotonic() < t_end and not any(isinstance(i, SlcanFrame) for i in items):
            try:
                items += parser.feed(os.read(master, 1024))
            except BlockingIOError:
                time.sleep(0.01)
        # python-can set the bit rate (S8) and opened the channel (O) before the frame
        assert "S8" in items and "O" in items
        assert SlcanFrame(0x1004060A, bytes.fromhex("e80f407a03ffdfc5"), True) in items
        os.write(master, encode_frame(0x14040A14, b"\x05\x08\x41"))
        msg = link.recv(2.0)
        assert msg.arbitration_id == 0x14040A14 and bytes(msg.data) == b"\x05\x08\x41"
    finally:
        link.close()
        os.close(master)
        os.close(slave)
