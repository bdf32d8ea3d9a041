"""System YAML: the committed example runs; five mistakes give five located problems at once."""

import textwrap
from pathlib import Path

import numpy as np
import pytest

from bench.blocks.trust import Trust, trusting
from bench.cosim.master import Master
from bench.cosim.yaml_system import SystemFile, load_system, system_from_dict
from bench.errors import ConfigError, ValidationErrors
from bench.yamlio import load_yaml_text

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "testcases" / "systems" / "example.yaml"


def write(tmp_path, text, name="sys.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text).lstrip())
    return p


def test_example_loads_runs_and_settles_at_the_reference():
    s = load_system(EXAMPLE)
    assert s.metadata["stop_time_s"] == 5.0 and s.step_s == 1e-3
    assert s.blocks["ctrl"].period_ticks == 10 and s.blocks["delay"].n == 60
    r = Master(s).run(s.metadata["stop_time_s"])
    y = r["plant.y"]
    assert np.max(np.abs(y[r.time < 0.56])) < 2e-3     # only sensor noise before step + delay
    assert abs(y[-1] - np.deg2rad(10.0)) < np.deg2rad(0.5)
    assert r.stopped_by is None


def test_connection_forms_and_rates(tmp_path):
    p = write(tmp_path, """
        step_s: 0.001
        blocks:
          src: {kind: ramp, params: {slope_per_s: 1.0}}
          g:   {kind: gain, params: {k: 2.0}, rate_hz: 100}
          h:   {kind: gain, params: {k: 3.0}}
        connections:
          - src.y -> g.u
          - [g.y, h.u]
        """)
    s = load_system(p)
    assert s.metadata["stop_time_s"] is None
    r = Master(s).run(0.05)
    k = np.arange(len(r.time))
    np.testing.assert_allclose(r["h.y"], 6.0 * (k // 10) * 0.01, atol=1e-12)


def test_six_mistakes_are_reported_together_with_file_line_and_field(tmp_path):
    p = write(tmp_path, """
        step_s: 0.001
        stop_tim_s: 2.0
        blocks:
          ref:
            kind: stpe
            params: {time_s: 0.5}
          k:
            kind: gain
            params: {k: 2.0, gian: 1.0}
          lim:
            kind: saturation
            params: {lower: -1, upper: 1}
            rate_hz: 300
          d:
            kind: delay
            params: {delay_s: 0.0605}
        connections:
          - ref.y -> k.u
          - k.y -> d.uu
          - d.y -> lim.u
        """)
    with pytest.raises(ValidationErrors) as exc:
        load_system(p)
    probs = exc.value.problems
    f = str(p)
    expected = [
        (f"{f}:2:", "unknown key 'stop_tim_s' (did you mean 'stop_time_s'?)"),   # 1 schema
        (f"{f}:5:", "unknown block kind 'stpe' (did you mean 'step'?)"),         # 2 kind
        (f"{f}:9:", "unknown parameter 'gian'"),                                  # 3 parameter
        (f"{f}:13:", "block 'lim': rate_hz: 300 Hz is not a whole number"),       # 4 rate
        (f"{f}:14:", "delay_s = 0.0605 s is not a whole number"),                 # 5 delay grid
        (f"{f}:19:", "has no input 'uu' (did you mean 'u'?)"),                    # 6 port
    ]
    for where, what in expected:
        assert any(pr.startswith(where) and what in pr for pr in probs), (where, what, probs)
    # plus the consequence of mistake 6, which is true and useful: d.u itself is left unwired
    assert f"{f}:14: input d.u [*] is not connected" in probs
    assert len(probs) == 7
    lines = [int(pr[len(f) + 1:].split(":")[0]) for pr in probs]
    assert lines == sorted(lines)  # in file order
    # the CLI shows them as one header plus one line each
    assert str(exc.value).splitlines()[0] == f"{f}: 7 problems"


def test_schema_type_errors_and_semantic_errors_come_together(tmp_path):
    p = write(tmp_path, """
        step_s: -1
        blocks:
          a: {kind: constant, params: {value: 1.0}, rate_hz: fast}
          b: {kind: gain, params: {}}
          c: {kind: saturation, params: {lower: 1.0, upper: 0.0}}
        connections:
          - a.y => b.u
          - [a.y]
        """)
    with pytest.raises(ValidationErrors) as exc:
        load_system(p)
    text = "\n".join(exc.value.problems)
    f = str(p)
    assert f"{f}:1: step_s:" in text and "expected a number >= 1e-06 and <= 1 s" in text
    assert f"{f}:3: blocks.a.rate_hz:" in text
    assert f"{f}:4: block 'b' (gain): missing parameter 'k'" in text
    assert f"{f}:5: block 'c' (saturation): expected lower <= upper" in text
    assert f"{f}:7:" in text and f"{f}:8:" in text  # both malformed connections, with their lines


def test_block_error_points_at_the_parameter_line(tmp_path):
    p = write(tmp_path, """
        step_s: 0.001
        blocks:
          n:
            kind: noise
            params:
              seed: 1
              variance: -2.0
        """)
    with pytest.raises(ValidationErrors) as exc:
        load_system(p)
    assert exc.value.problems == [f"{p}:7: block 'n' (noise): variance: expected a number "
                                  f">= 0, got -2.0"]


def test_relative_csv_path_is_taken_from_the_yaml_folder(tmp_path, monkeypatch):
    (tmp_path / "sig.csv").write_text("time,v\n0,0\n1,2\n")
    p = write(tmp_path, """
        step_s: 0.01
        blocks:
          tab: {kind: table, params: {path: sig.csv}}
        """)
    monkeypatch.chdir(ROOT)
    r = Master(load_system(p)).run(1.0)
    np.testing.assert_allclose(r["tab.y"], 2.0 * r.time, atol=1e-12)


def test_embedded_system_from_a_loaded_dict_keeps_lines():
    doc = load_yaml_text(textwrap.dedent("""
        name: some case
        system:
          step_s: 0.001
          blocks:
            g: {kind: gain, params: {k: 1.0}}
        """), source="case.yaml")
    with pytest.raises(ValidationErrors) as exc:
        system_from_dict(doc["system"], source="case.yaml")
    assert exc.value.problems == ["case.yaml:6: input g.u [*] is not connected"]


def test_not_a_mapping_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="expected a mapping"):
        system_from_dict(["a"], source="x.yaml")
    with pytest.raises(ConfigError, match="file not found"):
        load_system(tmp_path / "none.yaml")


def test_schema_is_exported_for_editors():
    schema = SystemFile.model_json_schema()
    assert {"step_s", "blocks", "connections"} <= set(schema["properties"])


class Decay:
    """A model object for the python_plant kind: dx/dt = -a x + u, y = x."""

    inputs = (("u", "1"),)
    outputs = (("y", "1"),)

    def __init__(self, a=1.0):
        self.a = a
        self.x0 = (1.0,)

    def f(self, t, x, u):
        return -self.a * x + u

    def g(self, t, x, u):
        return x


def test_python_plant_kind_from_yaml(tmp_path):
    p = write(tmp_path, f"""
        step_s: 0.01
        blocks:
          zero: {{kind: constant, params: {{value: 0.0}}}}
          p:
            kind: python_plant
            params: {{model: "{__name__}:Decay", model_params: {{a: 2.0}}, substeps: 2}}
        connections: [zero.y -> p.u]
        """)
    with trusting(Trust(str(Path(__file__).parent), (__name__,))):  # this file is the workspace
        r = Master(load_system(p)).run(1.0)
    np.testing.assert_allclose(r["p.y"], np.exp(-2.0 * r.time), rtol=1e-8)
