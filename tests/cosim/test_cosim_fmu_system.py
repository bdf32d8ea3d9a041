"""A C FMU the project builds (fmus/lag, FMI 2 and 3) beside the Python LTI block in one YAML system."""

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from bench.cosim.master import Master
from bench.cosim.yaml_system import system_from_dict
from bench.yamlio import load_yaml_text

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def lag_fmu(request, tmp_path_factory):
    from bench.blocks.fmu_build import build_fmu

    out = tmp_path_factory.mktemp(f"fmi{request.param}") / "lag.fmu"
    return build_fmu(ROOT / "fmus" / "lag", fmi_version=request.param, out=out)


def test_fmu_lag_and_lti_lag_agree_with_the_exponential(lag_fmu):
    text = textwrap.dedent(f"""
        step_s: 0.001
        blocks:
          u:   {{kind: step, params: {{time_s: 0.1, final: 2.0}}}}
          fmu: {{kind: fmu, params: {{path: "{lag_fmu}", start: {{T: 0.2, K: 1.0}}, substeps: 4}}}}
          lti: {{kind: lti, params: {{num: [1.0], den: [0.2, 1.0]}}}}
          gap: {{kind: sum, params: {{signs: "+-"}}}}
        connections:
          - u.y -> fmu.u
          - u.y -> lti.u
          - fmu.y -> gap.u1
          - lti.y -> gap.u2
        """)
    system = system_from_dict(load_yaml_text(text, source="fmu.yaml"), source="fmu.yaml")
    r = Master(system).run(1.0)
    t = r.time
    exact = np.where(t >= 0.1 - 1e-12, 2.0 * (1.0 - np.exp(-(t - 0.1) / 0.2)), 0.0)
    np.testing.assert_allclose(r["lti.y"], exact, atol=1e-12)
    np.testing.assert_allclose(r["fmu.y"], exact, atol=1e-9)
    assert np.max(np.abs(r["gap.y"])) < 1e-9
    assert math.isclose(r["fmu.y"][-1], 2.0 * (1 - math.exp(-4.5)), rel_tol=1e-9)
