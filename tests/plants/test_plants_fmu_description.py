"""The quadrotor FMU's interface: generated files up to date, defaults = params.yaml, fmpy
validation, same ports as the Python plant."""

from __future__ import annotations

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from bench.plants.fmu_description import generated_files
from bench.plants.quadrotor import DISTURBANCE_INPUTS, OUTPUT_NAMES, QuadrotorBlock
from bench.vehicle import VehicleParams, load_vehicle


def test_generated_files_are_up_to_date():
    for path, text in generated_files().items():
        assert path.read_text(encoding="utf-8") == text, (
            f"{path.name} is stale: run .venv/bin/python -m bench.plants.fmu_description")


def test_fmu_validates_with_fmpy(quadrotor_fmu):
    assert validate_fmu(str(quadrotor_fmu)) == []


def test_fmu_defaults_match_params_yaml(quadrotor_fmu):
    md = read_model_description(str(quadrotor_fmu))
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    vehicle = load_vehicle()
    for name in VehicleParams.model_fields:
        if name == "delay_s":  # delays are blocks of their own, not plant parameters
            continue
        assert start[name] == getattr(vehicle, name), name
    assert start["f_t_cmd"] == pytest.approx(vehicle.hover_command, rel=1e-15)


def test_fmu_and_python_plant_share_port_names(quadrotor_fmu):
    md = read_model_description(str(quadrotor_fmu))
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    ins = {v.name for v in md.modelVariables if v.causality == "input"}
    assert outs == list(OUTPUT_NAMES)
    for mode in ("commands", "motors"):
        assert {p.name for p in QuadrotorBlock("p", input_mode=mode).inputs} <= ins
    assert {p.name for p in DISTURBANCE_INPUTS} <= ins
    units = {v.name: v.declaredType or v.unit for v in md.modelVariables}
    assert units["acc_x"] == "m/s2" and units["tau_wx"] == "N.m" and units["phi"] == "rad"


def test_ensure_fmu_builds_the_default_path_when_stale(tmp_path):
    import shutil

    from bench.blocks.fmu_build import ensure_fmu

    # a private copy of the sources so the shared fmus/quadrotor.fmu is not touched
    src = tmp_path / "quadrotor"
    shutil.copytree(generated_files().popitem()[0].parent, src)
    fmu = ensure_fmu(tmp_path / "quadrotor.fmu")
    assert fmu.is_file()
    mtime = fmu.stat().st_mtime_ns
    assert ensure_fmu(tmp_path / "quadrotor.fmu").stat().st_mtime_ns == mtime  # fresh: kept
