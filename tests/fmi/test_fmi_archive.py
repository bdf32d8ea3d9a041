"""FMU archives: corrupt, non-FMU, escaping paths, duplicate entries, Model Exchange only."""

from __future__ import annotations

import re
import warnings
import zipfile
from pathlib import Path

import pytest

from bench.blocks.fmu import FMUBlock
from bench.blocks.fmu_build import ensure_fmu
from bench.cosim.master import Master
from bench.cosim.system import System
from bench.errors import FMUError
from bench.fmi import open_fmu, safe_extract

FMUS = Path(__file__).resolve().parents[2] / "fmus"


@pytest.fixture(scope="module")
def lag2():
    return ensure_fmu(FMUS / "lag.fmu")


def rewrite(src: Path, dst: Path, edit) -> Path:
    """Copy the zip ``src`` to ``dst`` passing each (name, bytes) through ``edit``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            for name, data in edit(info.filename, zin.read(info)):
                zout.writestr(name, data)
    return dst


def test_corrupt_zip(tmp_path):
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"PK\x03\x04 this is not really a zip" * 10)
    with pytest.raises(FMUError, match=r"bad\.fmu: not an FMU: cannot read it as a zip archive"):
        open_fmu(bad)


def test_truncated_zip(tmp_path, lag2):
    data = lag2.read_bytes()
    cut = tmp_path / "cut.fmu"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(FMUError, match="cut.fmu"):
        open_fmu(cut)


def test_zip_without_model_description(tmp_path):
    z = tmp_path / "notfmu.fmu"
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr("readme.txt", "hello")
    with pytest.raises(FMUError, match="no modelDescription.xml"):
        open_fmu(z)


def test_missing_file(tmp_path):
    with pytest.raises(FMUError, match="FMU file not found"):
        open_fmu(tmp_path / "nope.fmu")


@pytest.mark.parametrize("evil", ["../escape.txt", "/tmp/bench-abs-escape.txt", "a/../../escape.txt",
                                  "C:/escape.txt"])
def test_paths_escaping_the_folder_are_refused(tmp_path, lag2, evil):
    z = rewrite(lag2, tmp_path / "evil.fmu",
                lambda n, d: [(n, d)] + ([(evil, b"x")] if n == "modelDescription.xml" else []))
    dest = tmp_path / "out" / "inner"
    dest.mkdir(parents=True)
    with pytest.raises(FMUError, match=re.escape(f"refusing archive entry {evil!r}")):
        safe_extract(z, dest)
    assert not (tmp_path / "out" / "escape.txt").exists()
    assert not (tmp_path / "escape.txt").exists()
    with pytest.raises(FMUError, match="escapes the extraction folder"):
        FMUBlock("x", z)


def test_duplicate_entries_are_tolerated(tmp_path, lag2):
    """Some exporters write an entry twice; the last one wins, as zipfile.read does."""
    def dup(name, data):
        if name == "modelDescription.xml":
            return [(name, b"<broken"), (name, data)]
        return [(name, data)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns about the duplicate name while writing
        z = rewrite(lag2, tmp_path / "dup.fmu", dup)
    with zipfile.ZipFile(z) as zf:
        assert [i.filename for i in zf.infolist()].count("modelDescription.xml") == 2
    block = FMUBlock("lag", z, start={"u": 1.0})
    r = Master(System(step_s=1e-3).add(block)).run(0.1)
    assert r["lag.y"][-1] == pytest.approx(1 - 2.718281828459045 ** -1, abs=1e-9)


def test_model_exchange_only_is_refused(tmp_path, lag2):
    def to_me(name, data):
        if name == "modelDescription.xml":
            text = re.sub(rb"<CoSimulation[^>]*/>", b'<ModelExchange modelIdentifier="lag"/>', data)
            assert text != data
            return [(name, text)]
        return [(name, data)]
    z = rewrite(lag2, tmp_path / "me.fmu", to_me)
    with pytest.raises(FMUError, match=r"me\.fmu: FMU 'lag' has Model Exchange but no "
                                       r"Co-Simulation interface"):
        FMUBlock("me", z)


def test_unsupported_fmi_version(tmp_path, lag2):
    z = rewrite(lag2, tmp_path / "v1.fmu",
                lambda n, d: [(n, d.replace(b'fmiVersion="2.0"', b'fmiVersion="1.0"'))])
    with pytest.raises(FMUError, match="not supported"):
        FMUBlock("v1", z)


def test_malformed_model_description(tmp_path, lag2):
    z = rewrite(lag2, tmp_path / "mal.fmu",
                lambda n, d: [(n, d[:200] if n == "modelDescription.xml" else d)])
    with pytest.raises(FMUError, match="not well-formed XML"):
        open_fmu(z)
