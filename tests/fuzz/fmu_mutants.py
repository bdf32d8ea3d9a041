"""Hostile FMU archives made from a good one: bombs, escaping paths, bad XML, missing binaries.

Used by the FMU fuzz test here and by tests/fmi/test_fmi_resources.py.  Written with the
standard zip layout by hand where zipfile cannot (a pre-compressed 3 GiB entry), so the archives
are what a hostile exporter could really ship.
"""

from __future__ import annotations

import struct
import zipfile
import zlib
from pathlib import Path

GiB = 1 << 30


def _gf2_times(mat, vec):
    total, i = 0, 0
    while vec:
        if vec & 1:
            total ^= mat[i]
        vec >>= 1
        i += 1
    return total


def _gf2_square(mat):
    return [_gf2_times(mat, mat[n]) for n in range(32)]


def crc32_combine(crc1: int, crc2: int, len2: int) -> int:
    """CRC-32 of A + B from crc(A), crc(B) and len(B) (zlib's crc32_combine)."""
    if len2 == 0:
        return crc1
    op = [0xEDB88320] + [1 << n for n in range(31)]  # the operator of one zero bit
    op = _gf2_square(_gf2_square(op))  # four zero bits
    while len2:  # op squared: one zero byte, then 2, 4, ... bytes; applied per bit of len2
        op = _gf2_square(op)
        if len2 & 1:
            crc1 = _gf2_times(op, crc1)
        len2 >>= 1
    return crc1 ^ crc2


def zeros_deflated(size: int, block: int = 1 << 24) -> tuple[bytes, int]:
    """(raw deflate stream, CRC-32) of ``size`` zero bytes, without compressing all of them:
    one full-flushed block of ``block`` zeros repeated (a full flush makes blocks independent)."""
    assert size % block == 0
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    one = c.compress(bytes(block)) + c.flush(zlib.Z_FULL_FLUSH)
    n = size // block
    stream = one * n + zlib.compressobj(9, zlib.DEFLATED, -15).flush(zlib.Z_FINISH)
    crc_block, crc = zlib.crc32(bytes(block)), 0
    for _ in range(n):  # n <= a few hundred: cheap
        crc = crc32_combine(crc, crc_block, block)
    return stream, crc


def write_zip(dst: Path, entries) -> Path:
    """Write ``entries`` ((name, method, crc, compressed bytes, uncompressed size)) as a zip."""
    local, central = bytearray(), bytearray()
    for name, method, crc, data, size in entries:
        raw = name.encode()
        offset = len(local)
        local += struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, method, 0, 0, crc, len(data), size,
                             len(raw), 0) + raw + data
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, method, 0, 0, crc,
                               len(data), size, len(raw), 0, 0, 0, 0, 0, offset) + raw
    eocd = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(entries), len(entries), len(central),
                       len(local), 0)
    dst.write_bytes(bytes(local + central + eocd))
    return dst


def entries_of(fmu: Path):
    """The entries of ``fmu`` as :func:`write_zip` takes them."""
    out = []
    with zipfile.ZipFile(fmu) as zf:
        for info in zf.infolist():
            data = zf.read(info)
            c = zlib.compressobj(6, zlib.DEFLATED, -15)
            out.append((info.filename, 8, zlib.crc32(data), c.compress(data) + c.flush(), len(data)))
    return out


def bomb(good: Path, dst: Path, size: int = 3 * GiB) -> Path:
    """``good`` plus ``resources/zeros.bin``: ``size`` zero bytes in a few MB (a zip bomb)."""
    stream, crc = zeros_deflated(size)
    return write_zip(dst, entries_of(good) + [("resources/zeros.bin", 8, crc, stream, size)])


def many_files(good: Path, dst: Path, n: int) -> Path:
    """``good`` plus ``n`` empty resource files."""
    empty = (8, 0, b"\x03\x00", 0)
    return write_zip(dst, entries_of(good) + [(f"resources/f{i}", *empty) for i in range(n)])


def edited(good: Path, dst: Path, edit) -> Path:
    """Copy ``good`` passing each (name, bytes) through ``edit`` -> list of (name, bytes)."""
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            for name, data in edit(info.filename, zin.read(info)):
                zout.writestr(name, data)
    return dst


def without_binaries(good: Path, dst: Path) -> Path:
    return edited(good, dst, lambda n, d: [] if n.startswith("binaries/") else [(n, d)])


def slipping(good: Path, dst: Path, evil: str = "../escape.txt") -> Path:
    return edited(good, dst, lambda n, d: [(n, d)] + ([(evil, b"x")] if n == "modelDescription.xml" else []))


def bad_xml(good: Path, dst: Path, cut: int = 200) -> Path:
    return edited(good, dst, lambda n, d: [(n, d[:cut] if n == "modelDescription.xml" else d)])
