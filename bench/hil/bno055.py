"""Bosch BNO055 over UART: frames, a response parser, a host driver and the chip-to-body mapping.

Usage::

    imu = Bno055(SerialLink.open("/dev/ttyUSB0"), ImuMapping())   # chip flat, x forward
    imu.configure()                       # CHIP_ID, SI units, NDOF fusion
    s = imu.read_sample()                 # ImuSample: phi [rad], p [rad/s], acc_x [m/s^2] ...

The mapping takes the chip's axes to the bench's NED body frame.

Protocol (datasheet BST-BNO055-DS000 §4.7, PS1=1 PS0=0, 115200 8N1, at most 128 bytes a transfer):

* write: host ``AA 00 <reg> <len> <data...>`` -> device ``EE 01`` (WRITE_SUCCESS: a good write
  is acknowledged with an ``EE`` header too, so an ``EE`` is not by itself an error) or ``EE <err>``;
* read: host ``AA 01 <reg> <len>`` -> ``BB <len> <data...>`` or ``EE <err>``;
* status 07 = bus overrun: the fusion MCU was busy; it clears in 100-400 ms, the driver retries.

The UART protocol has no checksum, so garbage that happens to look like a header cannot be told
from a response; the parser resynchronises byte by byte (a header followed by an impossible length
or status is skipped), counts errors, and the driver flushes its input and retries a request.
Values are int16 little-endian; scaling follows the UNIT_SEL the driver writes (m/s^2, rad/s, rad).
"""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass, field

import numpy as np

from bench.errors import ConfigError, HardwareError

START, OP_WRITE, OP_READ = 0xAA, 0x00, 0x01
RESP_DATA, RESP_STATUS = 0xBB, 0xEE
MAX_LEN = 128

STATUS_NAMES = {
    0x01: "WRITE_SUCCESS", 0x02: "READ_FAIL", 0x03: "WRITE_FAIL", 0x04: "REGMAP_INVALID_ADDRESS",
    0x05: "REGMAP_WRITE_DISABLED", 0x06: "WRONG_START_BYTE", 0x07: "BUS_OVER_RUN_ERROR",
    0x08: "MAX_LENGTH_ERROR", 0x09: "MIN_LENGTH_ERROR", 0x0A: "RECEIVE_CHARACTER_TIMEOUT",
}
WRITE_SUCCESS, BUS_OVERRUN = 0x01, 0x07

# page-0 registers
CHIP_ID, ACC_DATA, MAG_DATA, GYR_DATA, EUL_DATA = 0x00, 0x08, 0x0E, 0x14, 0x1A
QUA_DATA, LIA_DATA, GRV_DATA, TEMP = 0x20, 0x28, 0x2E, 0x34
CALIB_STAT, SYS_STATUS, SYS_ERR, UNIT_SEL, OPR_MODE, PWR_MODE, SYS_TRIGGER, PAGE_ID = (
    0x35, 0x39, 0x3A, 0x3B, 0x3D, 0x3E, 0x3F, 0x07)
CHIP_ID_VALUE = 0xA0
MODE_CONFIG, MODE_IMU, MODE_NDOF = 0x00, 0x08, 0x0C
#: UNIT_SEL the driver writes: accel m/s^2 (bit0=0), gyro rad/s (bit1=1), Euler rad (bit2=1)
UNIT_SEL_SI = 0x06

#: LSB per unit (datasheet tables 3-17, 3-22, 3-28)
ACC_LSB_PER_M_S2 = 100.0
GYR_LSB_PER_DPS, GYR_LSB_PER_RAD_S = 16.0, 900.0
EUL_LSB_PER_DEG, EUL_LSB_PER_RAD = 16.0, 900.0

#: the burst the bench reads every period: ACC, MAG, GYR, EUL (0x08..0x1F, 24 bytes ~ 2.6 ms of wire)
BURST_REG, BURST_LEN = ACC_DATA, 24


def encode_read(reg: int, length: int) -> bytes:
    """Host read request ``AA 01 reg len``."""
    if not 1 <= length <= MAX_LEN:
        raise ValueError(f"BNO055 read length: expected 1..{MAX_LEN}, got {length}")
    return bytes((START, OP_READ, reg & 0xFF, length))


def encode_write(reg: int, data: bytes) -> bytes:
    """Host write request ``AA 00 reg len data...``."""
    if not 1 <= len(data) <= MAX_LEN:
        raise ValueError(f"BNO055 write length: expected 1..{MAX_LEN}, got {len(data)}")
    return bytes((START, OP_WRITE, reg & 0xFF, len(data))) + bytes(data)


def encode_data_response(data: bytes) -> bytes:
    """Device read response ``BB len data...``."""
    return bytes((RESP_DATA, len(data))) + bytes(data)


def encode_status(status: int) -> bytes:
    """Device status response ``EE status``."""
    return bytes((RESP_STATUS, status))


@dataclass(frozen=True)
class Response:
    """A device response: ``data`` for ``BB``, else ``status`` for ``EE``."""

    status: int | None = None
    data: bytes | None = None

    @property
    def ok_write(self) -> bool:
        """The device acknowledged a write (``EE 01``)."""
        return self.status == WRITE_SUCCESS


@dataclass(frozen=True)
class Request:
    """A host request, as the (emulated) device parses it."""

    op: int
    reg: int
    length: int
    data: bytes = b""


class ResponseParser:
    """Host-side incremental parser of device responses with byte-wise resynchronisation.

    Parameters
    ----------
    expected_len : int, optional
        Length of the read in flight; a ``BB`` with another length is garbage.  ``None`` accepts
        1..128.

    Attributes
    ----------
    errors : int
        Garbage runs skipped and impossible headers.
    """

    def __init__(self, expected_len: int | None = None):
        self.expected_len = expected_len
        self._buf = bytearray()
        self.errors = 0
        self._in_garbage = False

    def reset(self, expected_len: int | None = None) -> None:
        """Forget buffered bytes (the host flushed its input before a new request)."""
        self._buf.clear()
        self.expected_len = expected_len
        self._in_garbage = False

    def _skip(self) -> None:
        del self._buf[0]
        if not self._in_garbage:
            self.errors += 1
            self._in_garbage = True

    def feed(self, data: bytes) -> list[Response]:
        """Consume ``data``; return the responses completed by it."""
        self._buf.extend(data)
        out: list[Response] = []
        buf = self._buf
        while buf:
            head = buf[0]
            if head not in (RESP_DATA, RESP_STATUS):
                self._skip()
                continue
            if len(buf) < 2:
                break
            if head == RESP_STATUS:
                if buf[1] in STATUS_NAMES:
                    out.append(Response(status=buf[1]))
                    del buf[:2]
                    self._in_garbage = False
                else:
                    self._skip()
                continue
            n = buf[1]
            valid = (n == self.expected_len) if self.expected_len else 1 <= n <= MAX_LEN
            if not valid:
                self._skip()
                continue
            if len(buf) < 2 + n:
                break
            out.append(Response(data=bytes(buf[2:2 + n])))
            del buf[:2 + n]
            self._in_garbage = False
        return out


class RequestParser:
    """Device-side incremental parser of host requests (the emulated BNO055), with resync."""

    def __init__(self):
        self._buf = bytearray()
        self.errors = 0

    def feed(self, data: bytes) -> list[Request]:
        """Consume ``data``; return the host requests completed by it (garbage is skipped and counted)."""
        self._buf.extend(data)
        out: list[Request] = []
        buf = self._buf
        while buf:
            if buf[0] != START:
                del buf[0]
                self.errors += 1
                continue
            if len(buf) < 4:
                break
            op, reg, n = buf[1], buf[2], buf[3]
            if op not in (OP_READ, OP_WRITE) or not 1 <= n <= MAX_LEN:
                del buf[0]
                self.errors += 1
                continue
            if op == OP_READ:
                out.append(Request(op, reg, n))
                del buf[:4]
                continue
            if len(buf) < 4 + n:
                break
            out.append(Request(op, reg, n, bytes(buf[4:4 + n])))
            del buf[:4 + n]
        return out


# -- axes and Euler convention ---------------------------------------------------------------
_EULER_NAMES = ("heading", "roll", "pitch")


@dataclass(frozen=True)
class ImuMapping:
    """How the BNO055's axes and Euler angles map to the bench's body frame (NED: x forward,
    y right, z down) and its Euler angles (phi, theta, psi, eq. 1-4).

    The BNO055 names its angles unlike aircraft: its *pitch* is the rotation about the chip's x
    axis (range +-180 deg), its *roll* about the chip's y axis (+-90 deg), its *heading* about z
    (0..360 deg, growing clockwise seen from above; Bosch forum and datasheet Table 3-13).  The
    default assumes the chip flat with x forward, y left, z up: the body vector is
    ``axes @ sensor`` with ``axes = diag(1, -1, -1)``, phi = pitch (chip x is body x),
    theta = -roll (chip y is minus body y), psi = heading wrapped to (-pi, pi] (clockwise from
    above is positive NED yaw).  The datasheet's "clockwise" leaves the sense of pitch and roll
    open, so the tilt signs assume the right-hand rule about the chip axes: **check on the rig**
    that right wing down gives phi > 0 and nose up theta > 0, and flip a sign with a leading
    ``-`` if not.  A chip turned 90 deg about z (x to the right, y forward) is
    ``axes = ((0, 1, 0), (1, 0, 0), (0, 0, -1))``, ``euler = ("roll", "pitch", "heading")``.

    Parameters
    ----------
    axes : 3x3 nested sequence
        Rotation (signed permutation, determinant +1) from sensor to body axes, applied to the
        gyro and accelerometer vectors.
    euler : (str, str, str)
        The BNO055 angle giving phi, theta and psi: each ``heading``, ``roll`` or ``pitch``,
        optionally with a leading ``-``; each chip angle used once.
    offsets_rad : (phi, theta, psi)
        Mounting offsets subtracted after the mapping.
    """

    axes: tuple = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0))
    euler: tuple = ("pitch", "-roll", "heading")
    offsets_rad: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        R = np.asarray(self.axes, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ConfigError(f"IMU axes: expected a 3x3 rotation (orthonormal rows, determinant +1), "
                              f"got {self.axes!r}")
        picks = []
        for name in self.euler:
            sign, base = (-1.0, name[1:]) if str(name).startswith("-") else (1.0, str(name))
            if base not in _EULER_NAMES:
                raise ConfigError(f"IMU euler: expected heading, roll or pitch (optionally '-'), "
                                  f"got {name!r}")
            picks.append((_EULER_NAMES.index(base), sign))
        if len(picks) != 3 or len({i for i, _ in picks}) != 3:
            raise ConfigError(f"IMU euler: expected each of heading, roll, pitch once, got {self.euler!r}")
        object.__setattr__(self, "_R", R)
        object.__setattr__(self, "_picks", tuple(picks))

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 matrix taking a chip-frame vector to the body frame."""
        return self._R

    def euler_to_body(self, heading: float, roll: float, pitch: float) -> tuple[float, float, float]:
        """BNO055 (heading, roll, pitch) [rad] -> (phi, theta, psi) [rad], psi in (-pi, pi]."""
        chip = (heading, roll, pitch)
        phi, theta, psi = (sign * chip[i] - off for (i, sign), off in zip(self._picks, self.offsets_rad))
        return phi, theta, _wrap(psi)

    def body_to_euler(self, phi: float, theta: float, psi: float) -> tuple[float, float, float]:
        """Inverse of :meth:`euler_to_body` (the emulated BNO055); heading in [0, 2 pi), tilts wrapped."""
        chip = [0.0, 0.0, 0.0]
        for (i, sign), v, off in zip(self._picks, (phi, theta, psi), self.offsets_rad):
            chip[i] = (v + off) * sign
        heading = chip[0] % (2 * math.pi)
        return heading, _wrap(chip[1]), _wrap(chip[2])

    @classmethod
    def from_config(cls, cfg: dict | None) -> "ImuMapping":
        """The mapping of a case's ``hil.imu.mapping`` (``axes``, ``euler``, ``offsets_rad``);
        without one, the chip flat with x forward."""
        if not cfg:
            return cls()
        kw = dict(cfg)
        if "axes" in kw:
            kw["axes"] = tuple(tuple(float(v) for v in row) for row in kw["axes"])
        if "euler" in kw:
            kw["euler"] = tuple(str(v) for v in kw["euler"])
        if "offsets_rad" in kw:
            kw["offsets_rad"] = tuple(float(v) for v in kw["offsets_rad"])
        try:
            return cls(**kw)
        except TypeError as exc:
            raise ConfigError(f"IMU mapping: {exc}") from None


def _wrap(a: float) -> float:
    """Angle in (-pi, pi]."""
    a = math.fmod(a + math.pi, 2 * math.pi)
    if a <= 0:
        a += 2 * math.pi
    return a - math.pi


@dataclass
class ImuSample:
    """One IMU reading in the bench's body frame (SI units)."""

    phi: float
    theta: float
    psi: float
    p: float
    q: float
    r: float
    acc: tuple[float, float, float]
    t_ns: int = 0
    #: the raw sensor-frame values (for the log)
    raw: dict = field(default_factory=dict)


def decode_burst(data: bytes, mapping: ImuMapping, *, unit_sel: int = UNIT_SEL_SI,
                 t_ns: int = 0) -> ImuSample:
    """Decode the 24-byte burst 0x08..0x1F (ACC, MAG, GYR, EUL) into an :class:`ImuSample`."""
    if len(data) != BURST_LEN:
        raise ValueError(f"BNO055 burst: expected {BURST_LEN} bytes, got {len(data)}")
    v = struct.unpack("<12h", data)
    acc_s = np.array(v[0:3], dtype=float) / ACC_LSB_PER_M_S2
    gyr_lsb = GYR_LSB_PER_RAD_S if unit_sel & 0x02 else GYR_LSB_PER_DPS / (math.pi / 180.0)
    gyr_s = np.array(v[6:9], dtype=float) / gyr_lsb
    eul_lsb = EUL_LSB_PER_RAD if unit_sel & 0x04 else EUL_LSB_PER_DEG / (math.pi / 180.0)
    heading, roll, pitch = (x / eul_lsb for x in v[9:12])
    R = mapping.matrix
    gyr_b = R @ gyr_s
    acc_b = R @ acc_s
    phi, theta, psi = mapping.euler_to_body(heading, roll, pitch)
    return ImuSample(phi, theta, psi, float(gyr_b[0]), float(gyr_b[1]), float(gyr_b[2]),
                     (float(acc_b[0]), float(acc_b[1]), float(acc_b[2])), t_ns,
                     raw={"heading": heading, "roll": roll, "pitch": pitch,
                          "gyr": gyr_s.tolist(), "acc": acc_s.tolist()})


def encode_burst(sample: ImuSample, mapping: ImuMapping, *, unit_sel: int = UNIT_SEL_SI) -> bytes:
    """The 24 register bytes a BNO055 would hold for ``sample`` (emulated device; MAG = 0)."""
    R = mapping.matrix
    acc_s = R.T @ np.asarray(sample.acc, dtype=float)
    gyr_s = R.T @ np.array([sample.p, sample.q, sample.r])
    heading, roll, pitch = mapping.body_to_euler(sample.phi, sample.theta, sample.psi)
    gyr_lsb = GYR_LSB_PER_RAD_S if unit_sel & 0x02 else GYR_LSB_PER_DPS / (math.pi / 180.0)
    eul_lsb = EUL_LSB_PER_RAD if unit_sel & 0x04 else EUL_LSB_PER_DEG / (math.pi / 180.0)

    def i16(x: float) -> int:
        return max(-32768, min(32767, int(round(x))))

    vals = [i16(a * ACC_LSB_PER_M_S2) for a in acc_s] + [0, 0, 0] + [i16(g * gyr_lsb) for g in gyr_s]
    vals += [i16(heading * eul_lsb), i16(roll * eul_lsb), i16(pitch * eul_lsb)]
    return struct.pack("<12h", *vals)


class Bno055:
    """Host driver over a serial link (pyserial-like: write, read, in_waiting, reset_input_buffer).

    Parameters
    ----------
    link : SerialLink
    mapping : ImuMapping
    timeout_s : float
        Per-request response timeout [s].  A 24-byte burst is ~2.6 ms of wire time at 115200.
    retries : int
        Attempts per request on bus overrun (status 07), timeout or garbage.
    """

    def __init__(self, link, mapping: ImuMapping | None = None, *, timeout_s: float = 0.02,
                 retries: int = 5, overrun_wait_s: float = 0.005):
        self.link = link
        self.mapping = mapping or ImuMapping()
        self.timeout_s = timeout_s
        self.retries = retries
        self.overrun_wait_s = overrun_wait_s
        self.unit_sel = UNIT_SEL_SI
        self.parser = ResponseParser()
        #: counters: requests, timeouts, overruns, device error statuses
        self.requests = self.timeouts = self.overruns = self.device_errors = 0

    @property
    def parse_errors(self) -> int:
        """Bytes the response parser skipped or rejected so far."""
        return self.parser.errors

    def _once(self, request: bytes, expected_len: int | None) -> Response | None:
        self.link.reset_input_buffer()
        self.parser.reset(expected_len)
        self.link.write(request)
        self.requests += 1
        deadline = time.monotonic() + self.timeout_s
        while True:
            # read what is there (at least 1 byte, waiting at most the link timeout)
            chunk = self.link.read(max(1, self.link.in_waiting))
            if chunk:
                got = self.parser.feed(chunk)
                if got:
                    return got[0]
            if time.monotonic() >= deadline:
                # this thread may not have run for a while (GIL, scheduling): look once more
                # at what arrived before calling it a timeout
                if self.link.in_waiting:
                    got = self.parser.feed(self.link.read(self.link.in_waiting))
                    if got:
                        return got[0]
                self.timeouts += 1
                return None

    def _transact(self, request: bytes, expected_len: int | None, what: str) -> Response:
        last = "no response"
        for _ in range(self.retries):
            resp = self._once(request, expected_len)
            if resp is None:
                last = "no response (timeout)"
                continue
            if resp.status == BUS_OVERRUN:
                self.overruns += 1
                last = "bus overrun (07)"
                time.sleep(self.overrun_wait_s)
                continue
            return resp
        raise HardwareError(f"BNO055 on {self.link.description}: {what}: {last} after {self.retries} tries")

    def read(self, reg: int, length: int) -> bytes:
        """Read ``length`` registers from ``reg``; retries on overrun/timeout; raises on failure."""
        resp = self._transact(encode_read(reg, length), length, f"read 0x{reg:02X}+{length}")
        if resp.data is None:
            self.device_errors += 1
            raise HardwareError(f"BNO055 on {self.link.description}: read 0x{reg:02X}: device status "
                                f"0x{resp.status:02X} {STATUS_NAMES.get(resp.status, '?')}")
        return resp.data

    def write(self, reg: int, data: bytes) -> None:
        """Write registers; the device must answer ``EE 01`` (WRITE_SUCCESS)."""
        resp = self._transact(encode_write(reg, data), None, f"write 0x{reg:02X}")
        if not resp.ok_write:
            self.device_errors += 1
            code = resp.status if resp.status is not None else -1
            raise HardwareError(f"BNO055 on {self.link.description}: write 0x{reg:02X}: expected "
                                f"EE 01 (write success), got status 0x{code:02X} "
                                f"{STATUS_NAMES.get(code, '?')}")

    def configure(self, mode: int = MODE_NDOF, *, settle: bool = True) -> None:
        """Check CHIP_ID, go to CONFIG, select SI units, then ``mode`` (default NDOF fusion).

        Waits ~20 ms after CONFIG and ~10 ms after the new mode (datasheet table 3-6).
        """
        chip = self.read(CHIP_ID, 1)[0]
        if chip != CHIP_ID_VALUE:
            raise HardwareError(f"BNO055 on {self.link.description}: CHIP_ID expected 0xA0, got 0x{chip:02X}")
        self.write(OPR_MODE, bytes((MODE_CONFIG,)))
        if settle:
            time.sleep(0.025)
        self.write(UNIT_SEL, bytes((UNIT_SEL_SI,)))
        self.unit_sel = UNIT_SEL_SI
        self.write(OPR_MODE, bytes((mode,)))
        if settle:
            time.sleep(0.012)

    def read_sample(self) -> ImuSample:
        """One burst read (ACC, MAG, GYR, EUL) decoded to the body frame."""
        data = self.read(BURST_REG, BURST_LEN)
        return decode_burst(data, self.mapping, unit_sel=self.unit_sel, t_ns=time.monotonic_ns())

    def stats(self) -> dict:
        """Counters for the session summary: requests, timeouts, overruns, device and parse errors."""
        return {"requests": self.requests, "timeouts": self.timeouts, "overruns": self.overruns,
                "device_errors": self.device_errors, "parse_errors": self.parse_errors}
