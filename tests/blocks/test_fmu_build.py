"""The C FMU framework and builder: one source -> FMI 2 and FMI 3, zero warnings, fmpy-valid."""

from __future__ import annotations

import os
import shutil
import time
import zipfile
from pathlib import Path

import pytest

from bench.blocks.fmu_build import build_fmu, default_output, ensure_fmu
from bench.errors import FMUError

FMUS = Path(__file__).resolve().parents[2] / "fmus"
MODELS = ["lag", "feedthrough", "stop_at", "nan_after"]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", MODELS)
def test_models_build_without_warnings_and_validate(tmp_path, model, version):
    from fmpy import read_model_description, simulate_fmu
    from fmpy.validation import validate_fmu

    out = build_fmu(FMUS / model, fmi_version=version, out=tmp_path / f"{model}.fmu", werror=True)
    assert validate_fmu(str(out)) == []
    md = read_model_description(str(out))
    assert md.fmiVersion == f"{version}.0"
    with zipfile.ZipFile(out) as zf:
        names = zf.namelist()
    platform = "linux64" if version == 2 else "x86_64-linux"
    assert f"binaries/{platform}/{model}.so" in names or os.uname().machine != "x86_64"
    # a third-party importer (fmpy's own driver) runs it too
    result = simulate_fmu(str(out), stop_time=0.1, output_interval=0.01)
    assert len(result) == 11


def test_default_output_names():
    assert default_output(FMUS / "lag", 2) == FMUS / "lag.fmu"
    assert default_output(FMUS / "lag", 3) == FMUS / "lag.fmi3.fmu"


def test_token_mismatch_refuses_instantiation(tmp_path):
    """The GUID is compiled in from the XML: an FMU with an edited GUID cannot be instantiated."""
    from bench.blocks.fmu import FMUBlock

    src = tmp_path / "lag"
    shutil.copytree(FMUS / "lag", src)
    fmu = build_fmu(src, fmi_version=2)
    with zipfile.ZipFile(fmu) as zf:
        files = {n: zf.read(n) for n in zf.namelist()}
    xml = files["modelDescription.xml"].decode()
    start = xml.index('guid="{') + 7
    files["modelDescription.xml"] = (xml[:start] + "0" * 8 + xml[start + 8:]).encode()
    edited = tmp_path / "edited.fmu"
    with zipfile.ZipFile(edited, "w") as zf:
        for n, d in files.items():
            zf.writestr(n, d)
    block = FMUBlock("lag", edited)
    with pytest.raises(FMUError, match="does not match"):
        block.initialize(0.0)


def test_ensure_fmu_rebuilds_only_when_stale(tmp_path):
    src = tmp_path / "lag"
    shutil.copytree(FMUS / "lag", src)
    target = tmp_path / "lag.fmi3.fmu"
    built = ensure_fmu(target)
    assert built == target and target.is_file()
    first = target.stat().st_mtime_ns
    assert ensure_fmu(target).stat().st_mtime_ns == first  # up to date: untouched
    later = time.time() + 5
    os.utime(src / "model.c", (later, later))
    ensure_fmu(target)
    assert target.stat().st_mtime_ns != first


def test_ensure_fmu_without_sources(tmp_path):
    with pytest.raises(FMUError, match="no source folder"):
        ensure_fmu(tmp_path / "ghost.fmu")
    lone = tmp_path / "third_party.fmu"
    shutil.copyfile(ensure_fmu(FMUS / "lag.fmu"), lone)
    assert ensure_fmu(lone) == lone  # an FMU without sources is used as it is


def test_compiler_error_is_one_clear_error(tmp_path):
    src = tmp_path / "broken"
    shutil.copytree(FMUS / "lag", src)
    (src / "model.c").write_text((src / "model.c").read_text().replace("x[0] = r[VR_Y0];", "x[0] = ;"))
    with pytest.raises(FMUError, match=r"compiling FMI 2 FMU failed:(.|\n)*model\.c"):
        build_fmu(src, fmi_version=2)
    assert not (tmp_path / "broken.fmu").exists()  # nothing half-written


def test_warnings_fail_with_werror(tmp_path):
    src = tmp_path / "warn"
    shutil.copytree(FMUS / "lag", src)
    text = (src / "model.c").read_text().replace("(void)t;\n    x[0]", "int unused;\n    (void)t;\n    x[0]")
    (src / "model.c").write_text(text)
    from bench.blocks.fmu_build import FMUBuildWarning

    with pytest.warns(FMUBuildWarning, match="unused"):
        build_fmu(src, fmi_version=3)
    with pytest.raises(FMUError, match="unused"):
        build_fmu(src, fmi_version=3, werror=True)


def test_missing_description_and_sources(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FMUError, match="missing modelDescription3.xml"):
        build_fmu(tmp_path / "empty", fmi_version=3)
    with pytest.raises(FMUError, match="model source folder not found"):
        build_fmu(tmp_path / "none")
    with pytest.raises(FMUError, match="must be 2 or 3"):
        build_fmu(FMUS / "lag", fmi_version=1)
