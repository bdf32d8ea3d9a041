"""Fixtures for the plant tests: the quadrotor FMU built fresh (FMI 2 and 3) with -Werror."""

from __future__ import annotations

from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "fmus" / "quadrotor"


@pytest.fixture(scope="session")
def quadrotor_fmus(tmp_path_factory):
    """{2: path, 3: path} of the quadrotor FMU built from fmus/quadrotor into a temporary folder
    (warnings are errors: the bench's own FMUs build clean with -Wall -Wextra)."""
    from bench.blocks.fmu_build import build_fmu

    out = tmp_path_factory.mktemp("quadrotor_fmu")
    return {v: build_fmu(SRC, fmi_version=v, out=out / f"quadrotor{'' if v == 2 else '.fmi3'}.fmu",
                         werror=True) for v in (2, 3)}


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def quadrotor_fmu(request, quadrotor_fmus):
    """The quadrotor FMU, once per FMI version."""
    return quadrotor_fmus[request.param]
