"""Mutated FMU zips: never a traceback, never a hang.

Every hostile archive -- a zip bomb, too many entries, entries escaping the folder, a broken or
hostile model description, a missing or garbage binary, a truncated or bit-flipped zip, random
edits of the XML -- given to ``bench fmu info``, ``bench fmu run`` and a system file's ``kind:
fmu`` block (``bench sim``) is refused with exit 2 and one line naming the file, or runs
cleanly (an edit that leaves a valid FMU), within the per-input timeout.  The budget is fixed:
the same seeded mutants every run.
"""

from __future__ import annotations

import random
import re
import zipfile
from pathlib import Path

import pytest
from fmu_mutants import bad_xml, bomb, edited, entries_of, many_files, slipping, without_binaries, write_zip
from fuzz_harness import BenchPool, assert_clean_error, assert_clean_outcome, problems_of
from fuzz_inputs import ROOT

from bench.blocks.fmu_build import ensure_fmu

SEED, RANDOM_XML_EDITS, RANDOM_ZIP_EDITS = 14, 60, 30
RUN = ["--step-size", "0.001", "--stop-time", "0.01"]  # a mutated default experiment never hangs us


@pytest.fixture(scope="module")
def lag():
    return ensure_fmu(ROOT / "fmus" / "lag.fmu")


def _xml(name, data, fn):
    return [(name, fn(data) if name == "modelDescription.xml" else data)]


def hostile(lag: Path, d: Path) -> dict[str, Path]:
    """Named hostile archives, each made from the lag FMU."""
    out = {
        "bomb": bomb(lag, d / "bomb.fmu"),
        "too_many_entries": many_files(lag, d / "many.fmu", 10_001),
        "empty_file": d / "empty.fmu",
        "random_bytes": d / "random.fmu",
        "truncated_zip": d / "truncated.fmu",
        "no_model_description": edited(lag, d / "nomd.fmu",
                                       lambda n, b: [] if n == "modelDescription.xml" else [(n, b)]),
        "no_binaries": without_binaries(lag, d / "nobin.fmu"),
        "garbage_binary": edited(lag, d / "garbage.fmu", lambda n, b: [(n, random.Random(1).randbytes(
            len(b)) if n.startswith("binaries/") else b)]),
        "xml_cut": bad_xml(lag, d / "cut.fmu", 300),
        "xml_empty": bad_xml(lag, d / "xmlempty.fmu", 0),
        "xml_xxe": edited(lag, d / "xxe.fmu", lambda n, b: _xml(n, b, lambda x: x.replace(
            b"<fmiModelDescription", b'<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>'
            b"<fmiModelDescription", 1).replace(b'modelName="lag"', b'modelName="&e;"', 1))),
        "xml_laughs": edited(lag, d / "laughs.fmu", lambda n, b: _xml(n, b, lambda x: x.replace(
            b"<fmiModelDescription", b"<!DOCTYPE x [" + b"".join(
                b'<!ENTITY l%d "%s">' % (i, b"&l%d;" % (i - 1) * 10 if i else b"lol")
                for i in range(9)) + b"]><fmiModelDescription", 1).replace(
            b'modelName="lag"', b'modelName="&l8;"', 1))),
        "fmi_version_1": edited(lag, d / "v1.fmu", lambda n, b: _xml(n, b, lambda x: x.replace(
            b'fmiVersion="2.0"', b'fmiVersion="1.0"'))),
        "model_exchange_only": edited(lag, d / "me.fmu", lambda n, b: _xml(n, b, lambda x: re.sub(
            rb"<CoSimulation[^>]*/>", b'<ModelExchange modelIdentifier="lag"/>', x))),
        "wrong_guid": edited(lag, d / "guid.fmu", lambda n, b: _xml(n, b, lambda x: re.sub(
            rb'guid="[^"]*"', b'guid="{00000000-0000-0000-0000-000000000000}"', x))),
        "wrong_identifier": edited(lag, d / "ident.fmu", lambda n, b: _xml(n, b, lambda x: x.replace(
            b'modelIdentifier="lag"', b'modelIdentifier="../../lag"'))),
        "bad_value_reference": edited(lag, d / "vr.fmu", lambda n, b: _xml(n, b, lambda x: re.sub(
            rb'valueReference="\d+"', b'valueReference="4000000000"', x, count=2))),
        "bad_dependencies": edited(lag, d / "deps.fmu", lambda n, b: _xml(n, b, lambda x: x.replace(
            b'dependencies=""', b'dependencies="999 x"'))),
        "bad_start": edited(lag, d / "start.fmu", lambda n, b: _xml(n, b, lambda x: re.sub(
            rb'start="[^"]*"', b'start="1e999"', x))),
    }
    for i, evil in enumerate(["../escape.txt", "/tmp/bench-fuzz-abs.txt", "a/../../x", "C:/x",
                              "..\\..\\win.txt"]):
        out[f"zip_slip_{i}"] = slipping(lag, d / f"slip{i}.fmu", evil)
    out["empty_file"].write_bytes(b"")
    out["random_bytes"].write_bytes(random.Random(2).randbytes(5000))
    data = lag.read_bytes()
    out["truncated_zip"].write_bytes(data[: len(data) // 3])
    return out


def xml_edits(lag: Path, d: Path, n: int) -> list[Path]:
    """``n`` seeded random edits of the model description text, re-zipped."""
    rng = random.Random(SEED)
    md = zipfile.ZipFile(lag).read("modelDescription.xml")
    pieces = [b"<", b">", b'"', b"&", b"\x00", b"-1", b"1e308", b"nan", b"", b"</x>", b"\xff\xfe",
              b"Real", b"output", b"input", b"independent", b"0"]
    out = []
    for i in range(n):
        x = bytearray(md)
        for _ in range(rng.randint(1, 4)):
            a = rng.randrange(len(x))
            b = min(len(x), a + rng.randint(0, 40))
            x[a:b] = rng.choice(pieces) if rng.random() < 0.7 else bytes(x[rng.randrange(len(x)):][:b - a])
        text = bytes(x)
        out.append(edited(lag, d / f"xml{i}.fmu", lambda n, data, text=text: _xml(n, data, lambda _: text)))
    return out


def zip_edits(lag: Path, d: Path, n: int) -> list[Path]:
    """``n`` seeded byte flips, cuts and splices of the archive itself."""
    rng = random.Random(SEED + 1)
    data = lag.read_bytes()
    out = []
    for i in range(n):
        x = bytearray(data)
        kind = i % 3
        if kind == 0:
            for _ in range(rng.randint(1, 8)):
                x[rng.randrange(len(x))] ^= 1 << rng.randrange(8)
        elif kind == 1:
            del x[rng.randrange(len(x)):][: rng.randint(1, 500)]
        else:
            a = rng.randrange(len(x))
            x[a:a] = rng.randbytes(rng.randint(1, 200))
        p = d / f"zip{i}.fmu"
        p.write_bytes(bytes(x))
        out.append(p)
    return out


def system_file(d: Path, fmu: Path) -> Path:
    p = d / f"{fmu.stem}_system.yaml"
    p.write_text(f"step_s: 0.001\nstop_time_s: 0.01\nblocks:\n  plant:\n    kind: fmu\n"
                 f"    params: {{path: '{fmu}'}}\n")
    return p


#: hostile archives that still describe a valid FMU (they may run; nothing may leak or hang)
BENIGN = {"bad_dependencies", "xml_xxe", "xml_laughs", "bad_start"}
#: refused only when the library is loaded or instantiated (``bench fmu info`` reads the XML only)
AT_LOAD = {"no_binaries", "garbage_binary", "wrong_guid", "wrong_identifier", "bad_value_reference",
           "model_exchange_only"}


def test_hostile_fmus_are_one_line_errors(lag, tmp_path):
    hostile_fmus = hostile(lag, tmp_path)
    findings = []
    with BenchPool(cwd=tmp_path) as pool:
        for name, fmu in hostile_fmus.items():
            for args in (["fmu", "info", fmu], ["fmu", "run", fmu, *RUN, "-o", tmp_path / "o.csv"],
                         ["sim", system_file(tmp_path, fmu), "-o", tmp_path / "s.csv"]):
                out = pool.run(args)
                refuse = name not in BENIGN and not (name in AT_LOAD and args[1] == "info")
                if refuse:
                    bad = problems_of(out)
                    if not bad and Path(fmu).name not in out.stderr:
                        bad = [f"error does not name the file: {out}"]
                else:  # may run or be refused cleanly
                    bad = [] if out.code == 0 and "Traceback" not in out.stderr else problems_of(out)
                findings += [f"{name}: {b}" for b in bad]
    assert findings == [], "\n".join(findings)
    assert not (tmp_path.parent / "escape.txt").exists() and not Path("/tmp/bench-fuzz-abs.txt").exists()


def test_specific_refusals_say_what_was_wrong(lag, tmp_path):
    d = hostile(lag, tmp_path)
    with BenchPool(cwd=tmp_path) as pool:
        def line(name, cmd="info"):
            args = ["fmu", cmd, d[name]] + (RUN if cmd == "run" else [])
            return assert_clean_error(pool.run(args), names=d[name])

        assert "refusing to extract: it unpacks to 3.0 GiB" in line("bomb")
        n = 10_001 + len(entries_of(lag))
        assert f"{n} entries, more than the limit of 10000" in line("too_many_entries")
        assert "escapes the extraction folder" in line("zip_slip_0")
        assert "no modelDescription.xml" in line("no_model_description")
        assert "not well-formed XML" in line("xml_cut")
        assert "FMI version '1.0' is not supported" in line("fmi_version_1")
        assert "no binary for this platform" in line("no_binaries", "run")
        assert "cannot load" in line("garbage_binary", "run")
        assert "fmi2Instantiate failed" in line("wrong_guid", "run")
        assert "Model Exchange but no Co-Simulation" in line("model_exchange_only", "run")
        assert "not an FMU" in line("random_bytes")
    # the XXE entity is not expanded: the name is not /etc/passwd's text
    with BenchPool(cwd=tmp_path) as pool:
        out = pool.run(["fmu", "info", d["xml_xxe"], "--json"])
        assert "root:" not in out.stdout and "root:" not in out.stderr
        assert_clean_outcome(out, names=d["xml_xxe"])


def test_random_edits_of_the_description_and_the_zip(lag, tmp_path):
    mutants = xml_edits(lag, tmp_path, RANDOM_XML_EDITS) + zip_edits(lag, tmp_path, RANDOM_ZIP_EDITS)
    findings = []
    with BenchPool(cwd=tmp_path) as pool:
        for fmu in mutants:
            for args in (["fmu", "info", fmu], ["fmu", "run", fmu, *RUN, "-o", tmp_path / "o.csv"]):
                out = pool.run(args)
                try:
                    assert_clean_outcome(out, names=fmu)
                except AssertionError as exc:
                    findings.append(f"{fmu.name}: {exc}")
    assert findings == []


def test_write_zip_makes_real_archives(lag, tmp_path):
    """The hand-written zips are archives zipfile reads back entry for entry (self-check)."""
    p = write_zip(tmp_path / "copy.fmu", entries_of(lag))
    with zipfile.ZipFile(lag) as a, zipfile.ZipFile(p) as b:
        assert b.testzip() is None
        assert {n: a.read(n) for n in a.namelist()} == {n: b.read(n) for n in b.namelist()}
