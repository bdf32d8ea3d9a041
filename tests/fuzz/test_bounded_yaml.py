"""Hostile YAML: every finding reproduced, each now one line and exit 2.

What it guards against: a billion-laughs case once hung ``bench run --check`` (the error formatter
repr()'d the expanded value; 1.9 GB after 25 s); ``lq.Q`` with inf, ``delay_s: 1e308`` and a NUL
byte in ``controller:`` gave tracebacks.
"""

import pytest
import yaml
from fuzz_harness import assert_clean_error, run_bench
from fuzz_inputs import ROOT, base_case, write_yaml

LAUGHS = "\n".join(
    [f'l0: &l0 [{", ".join(["lol"] * 9)}]']
    + [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, 10)]) + "\n"


def test_billion_laughs_is_refused_before_expansion(case_dir):
    p = case_dir / "laughs.yaml"
    p.write_text(LAUGHS + "name: x\n")  # a fresh process, as a user runs it, 20 s to answer
    line = assert_clean_error(run_bench(["run", "--check", p], cwd=case_dir, timeout=20), names=p)
    assert "alias" in line


def test_billion_laughs_inside_a_valid_case_field(bench, case_dir):
    doc = yaml.safe_dump(base_case(case_dir), sort_keys=False)
    p = case_dir / "laughs_case.yaml"
    p.write_text(LAUGHS + doc.replace("description: ", "description: *l9\nx_description: ", 1))
    assert "alias" in assert_clean_error(bench(["run", "--check", p]), names=p)


def test_recursive_alias(bench, case_dir):
    p = case_dir / "rec.yaml"
    p.write_text("a: &a [1, *a]\n")
    assert "recursive alias" in assert_clean_error(bench(["run", "--check", p]))


def test_oversized_file_is_refused_unread(bench, case_dir):
    p = case_dir / "big.yaml"
    with open(p, "w") as f:
        f.write("a: [")
        f.write("1, " * (6 * 2**20))
        f.write("1]\n")
    assert "MiB" in assert_clean_error(bench(["run", "--check", p]), names=p)


def _case_line(path, key):
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if line.startswith(key))


def test_huge_delay_is_refused_with_its_range(bench, case_dir):
    p = write_yaml(case_dir / "delay.yaml", base_case(case_dir, delay_s=1e308))
    line = assert_clean_error(bench(["run", "--check", p]))
    assert line == (f"bench: error: {p}:{_case_line(p, 'delay_s')}: delay_s: expected a number "
                    f">= 0 and <= 10 s, got 1e+308")


def test_delay_written_as_text_that_overflows_is_refused(bench, case_dir):
    p = case_dir / "delay_text.yaml"
    text = yaml.safe_dump(base_case(case_dir), sort_keys=False)
    p.write_text(text.replace("delay_s: paper\n", "delay_s: '1e400'\n"))
    line = assert_clean_error(bench(["run", "--check", p]))
    assert f"{p}:{_case_line(p, 'delay_s')}: delay_s: Input should be a finite number" in line


def test_inf_in_lq_weights_is_refused(bench, case_dir):
    ctrl = yaml.safe_load((ROOT / "controllers" / "roll_lqg.yaml").read_text())
    ctrl["lq"]["Q"][0] = float("inf")
    c = write_yaml(case_dir / "ctrl.yaml", ctrl)
    p = write_yaml(case_dir / "case.yaml", base_case(case_dir, controller=str(c)))
    line = assert_clean_error(bench(["run", "--check", p]), names=c)
    assert "expected a finite number, got '.inf'" in line
    # and through bench design
    assert_clean_error(bench(["design", c]), names=c)


def test_huge_lq_weight_is_out_of_range(bench, case_dir):
    ctrl = yaml.safe_load((ROOT / "controllers" / "roll_lqg.yaml").read_text())
    ctrl["lq"]["Q"][0] = 1e300
    c = write_yaml(case_dir / "ctrl.yaml", ctrl)
    line = assert_clean_error(bench(["design", c]), names=c)
    assert "lq.Q.0: expected a number >= 0 and <= 1e+12, got 1e+300" in line


def test_nul_byte_in_controller_path(bench, case_dir):
    p = case_dir / "nul.yaml"
    text = yaml.safe_dump(base_case(case_dir), sort_keys=False)
    text = text.replace(f"controller: {ROOT}", f'controller: "{ROOT}\\0')
    text = text.replace("roll_lqg.yaml\n", 'roll_lqg.yaml"\n', 1)
    p.write_text(text)
    assert "NUL" in assert_clean_error(bench(["run", "--check", p]), names=p)


def test_vehicle_numbers_are_checked_against_their_range(bench, case_dir):
    v = write_yaml(case_dir / "vehicle.yaml", {"mass_kg": 1e308})
    p = write_yaml(case_dir / "case.yaml", base_case(case_dir, plant={"python": "quadrotor",
                                                                      "params": str(v)}))
    line = assert_clean_error(bench(["run", "--check", p]), names=v)
    assert "mass_kg: expected a number >= 0.001 and <= 1000 kg, got 1e+308" in line


def test_too_many_master_steps(bench, case_dir):
    p = write_yaml(case_dir / "steps.yaml", base_case(case_dir, duration_s=3600, step_s=1e-6))
    assert "master steps" in assert_clean_error(bench(["run", "--check", p]))


def test_error_never_prints_a_huge_value(bench, case_dir):
    p = write_yaml(case_dir / "long.yaml", base_case(case_dir, axis="r" * 100_000))
    line = assert_clean_error(bench(["run", "--check", p]), names=p)
    assert len(line) < 300


def test_card_number_parsed_from_text_to_inf_is_refused(bench, case_dir):
    card = case_dir / "card.yaml"
    card.write_text("kind: transfer_function\ninput: u\noutput: roll\nnum: ['1e400']\n"
                    "den: [1.0, 15.36, 0.0, 0.0]\n")
    p = write_yaml(case_dir / "case.yaml", base_case(case_dir, plant={"card": str(card)}))
    line = assert_clean_error(bench(["run", "--check", p]), names=card)
    assert f"{card}:4: num.0: Input should be a finite number, got '1e400'" in line
    card.write_text(card.read_text().replace("'1e400'", "1e400"))  # unquoted: a number
    line = assert_clean_error(bench(["run", "--check", p]), names=card)
    assert f"{card}:4: expected a finite number, got '1e400'" in line


def test_bounded_types_document_their_range_in_the_schema(bench, tmp_path):
    import json

    out = bench(["schema", "vehicle", "-o", tmp_path / "v.json"])
    assert out.code == 0, out
    mass = json.loads((tmp_path / "v.json").read_text())["properties"]["mass_kg"]
    assert (mass["minimum"], mass["maximum"], mass["unit"]) == (0.001, 1000.0, "kg")


def _system(tmp_path, old: str, new: str):
    text = (ROOT / "testcases" / "systems" / "example.yaml").read_text()
    assert old in text
    p = tmp_path / "system.yaml"
    p.write_text(text.replace(old, new))
    return p


@pytest.mark.parametrize("old, new, message", [
    ("step_s: 0.001 ", "step_s: 1e-300 ", "step_s: expected a number >= 1e-06 and <= 1 s"),
    ("delay_s: 0.06}", "delay_s: 1e308}", "delay_s: expected a number <= 3600, got 1e+308"),
    ("stop_time_s: 5.0 ", "stop_time_s: 1e308 ", "stop_time_s: expected a number > 0 and <= 1e+06"),
    ("stop_time_s: 5.0 ", "stop_time_s: 50000 ", "5e+07 steps of 0.001 s; at most 10,000,000"),
])
def test_system_numbers_that_overflowed_the_master(bench, tmp_path, old, new, message):
    # before: OverflowError tracebacks (exit 1) from the delay buffer and the tick count
    p = _system(tmp_path, old, new)
    assert message in assert_clean_error(bench(["sim", p, "-o", tmp_path / "o.csv"]), names=p)


@pytest.mark.parametrize("value", ["1e308", "-1", "nan"])
def test_sim_stop_time_option_is_checked(bench, tmp_path, value):
    p = _system(tmp_path, "stop_time_s: 5.0 ", "stop_time_s: 5.0 ")
    line = assert_clean_error(bench(["sim", p, "-o", tmp_path / "o.csv", "--stop-time", value]))
    assert "--stop-time: expected a number > 0 and <= 1e+06 s" in line
