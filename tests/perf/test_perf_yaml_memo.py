"""The parse memo of bench/yamlio.py (issue 18): a text parsed before is not parsed again, and
that must never be visible -- an edited file is read as edited (whatever its size and time
stamp), each caller owns its document, errors name each call's file."""

import os
from pathlib import Path

import pytest

from bench import yamlio
from bench.cases.schema import load_case
from bench.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def test_an_edited_file_of_the_same_size_and_time_stamp_is_read_as_edited(tmp_path):
    f = tmp_path / "vehicle.yaml"
    f.write_text("mass_kg: 1.25\narm_m: 0.20\n")
    st = f.stat()
    assert yamlio.load_yaml(f) == {"mass_kg": 1.25, "arm_m": 0.20}
    f.write_text("mass_kg: 1.75\narm_m: 0.20\n")  # same length
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))  # and the same time stamp
    assert f.stat().st_size == st.st_size and f.stat().st_mtime_ns == st.st_mtime_ns
    assert yamlio.load_yaml(f) == {"mass_kg": 1.75, "arm_m": 0.20}


def test_each_caller_gets_its_own_document_with_its_lines():
    text = "a: 1\nlist:\n  - x\n  - {k: [1, 2]}\nshared: &s {v: 3}\nagain: *s\n"
    first = yamlio.load_yaml_text(text)
    first["a"] = 99
    first["list"].append("added")
    first["list"][1]["k"].append(3)
    first.lines["a"] = 42
    second = yamlio.load_yaml_text(text)
    assert second == {"a": 1, "list": ["x", {"k": [1, 2]}], "shared": {"v": 3}, "again": {"v": 3}}
    assert second.lines == {"a": 1, "list": 2, "shared": 5, "again": 6} and second.line == 1
    assert second["list"].lines == [3, 4] and second["list"][1].lines == {"k": 4}
    assert isinstance(second["list"], yamlio.LocList) and isinstance(second["shared"], yamlio.LocDict)
    assert second["shared"] is second["again"]  # an alias is one node, as parsed
    assert second["list"] is not first["list"] and second["list"][1] is not first["list"][1]


def test_a_bad_text_fails_every_time_with_the_file_of_that_call():
    bad = "a: 1\nb: [1, 2\n"
    for source in ("first.yaml", "second.yaml"):
        with pytest.raises(ConfigError, match=rf"^{source}:\d+: not valid YAML"):
            yamlio.load_yaml_text(bad, source=source)
    with pytest.raises(ConfigError, match="duplicate key"):
        yamlio.load_yaml_text("a: 1\na: 2\n", source="dup.yaml")


def test_the_memo_keeps_a_bounded_number_of_small_documents():
    for i in range(yamlio.PARSED_KEPT + 20):
        assert yamlio.load_yaml_text(f"n: {i}\n") == {"n": i}
    big = "rows:\n" + "".join(f"  - {i}\n" for i in range(yamlio.PARSED_MAX_CHARS // 4))
    assert len(yamlio.load_yaml_text(big)["rows"]) == yamlio.PARSED_MAX_CHARS // 4
    assert len(yamlio._PARSED) <= yamlio.PARSED_KEPT and big not in yamlio._PARSED


def test_a_case_loads_the_same_from_the_memo():
    case = ROOT / "testcases" / "position_lqg_square.yaml"
    first, second = load_case(case), load_case(case)
    assert first == second and first is not second
