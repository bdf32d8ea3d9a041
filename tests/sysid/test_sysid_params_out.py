"""The parameter-file writer: replaced lines, kept comments, appended keys, validation."""

import pytest

from bench.errors import ConfigError
from bench.sysid.params_out import write_params, yaml_float
from bench.vehicle import DEFAULT_PARAMS, load_vehicle
from bench.yamlio import load_yaml_text


@pytest.mark.parametrize("value", [2.1758e-07, 1e-7, 9.0, 0.0235, 756.6, 1.5e6, 14.769e-6])
def test_yaml_float_reads_back_as_a_float(value):
    got = load_yaml_text(f"x: {yaml_float(value)}")["x"]
    assert isinstance(got, float) and got == pytest.approx(value, rel=1e-6)


def test_replaces_only_the_identified_lines(tmp_path):
    out = tmp_path / "v.yaml"
    v = write_params({"izz_kg_m2": 0.05, "delay_s.yaw": 0.045}, out, note="identified: test")
    assert v.izz_kg_m2 == 0.05 and v.delay_s.yaw == 0.045
    before = DEFAULT_PARAMS.read_text().splitlines()
    after = out.read_text().splitlines()
    changed = [(a, b) for a, b in zip(before, after) if a != b]
    assert len(before) == len(after) and len(changed) == 2
    assert after[before.index(next(b for b in before if b.startswith("izz_kg_m2")))].startswith(
        "izz_kg_m2: 0.05  # identified: test, ")
    assert "  yaw: 0.045  # identified: test" in out.read_text()  # nested key keeps its indent
    assert load_vehicle(out).delay_s.roll == 0.06


def test_nested_key_missing_from_base_is_inserted_or_appended(tmp_path):
    base = tmp_path / "base.yaml"
    base.write_text("mass_kg: 2.0   # weighed\ndelay_s:\n  roll: 0.05\n")
    out = tmp_path / "a.yaml"
    write_params({"delay_s.yaw": 0.03, "ixx_kg_m2": 0.03}, out, note="n", base=base)
    v = load_vehicle(out)
    assert (v.mass_kg, v.delay_s.roll, v.delay_s.yaw, v.ixx_kg_m2) == (2.0, 0.05, 0.03, 0.03)
    assert "# weighed" in out.read_text()
    base.write_text("mass_kg: 2.0\n")
    write_params({"delay_s.altitude": 0.01}, out, note="n", base=base)
    assert load_vehicle(out).delay_s.altitude == 0.01


def test_unknown_key_and_bad_value_are_errors(tmp_path):
    with pytest.raises(ConfigError, match="not a key"):
        write_params({"ixx": 0.1}, tmp_path / "x.yaml", note="n")
    with pytest.raises(ConfigError, match="izz_kg_m2"):
        write_params({"izz_kg_m2": -1.0}, tmp_path / "x.yaml", note="n")
    assert not (tmp_path / "x.yaml").exists()  # nothing written when the result is invalid
