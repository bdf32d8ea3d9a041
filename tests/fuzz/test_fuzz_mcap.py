"""Fuzzing MCAP logs: every ``bench log`` command on mutated logs gives a result or one clean line.

Seeds: a recorded closed loop (bench's own topics, events, verdict, attachments) and an imported
ULog (nested fields, protobuf ``/tf`` and ``/bench/log``).  Mutations (seeded, the same every run):
flipped bits, overwritten and zeroed stretches, inserted garbage, deleted stretches, cuts at random
offsets, record lengths set huge, a duplicated stretch.  On each mutant every ``bench log`` command
(info, info --json, recover, export, plot in its three views, compare, layout, import) and
``bench report`` must exit 0 or exit 2 with one ``bench: error:`` line, within the per-input
timeout; a recovered file must then be a complete log that reads back.

Budget: ``FAST`` mutants per seed in CI (the plots on every third), ``LARGE`` with
``BENCH_FUZZ_LARGE=1``.
"""

from __future__ import annotations

import os
import random
import struct
import sys
from pathlib import Path

import pytest
from fuzz_harness import outcome_problems
from fuzz_inputs import ROOT

sys.path.insert(0, str(ROOT / "tests" / "recording"))

FAST, LARGE = 10, 200


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    from log_writers import write_ulog_spec
    from recording_blocks import record_loop

    from bench.recording.imports import import_log

    d = tmp_path_factory.mktemp("mcap_seeds")
    record_loop(d / "loop.mcap", duration=1.5, chunk_s=0.25)
    import_log(write_ulog_spec(d / "f.ulg"), d / "flight.mcap")
    return {"loop": (d / "loop.mcap").read_bytes(), "flight": (d / "flight.mcap").read_bytes()}


def mutate(data: bytes, rng: random.Random) -> bytes:
    """One seeded mutation of an MCAP file's bytes."""
    b = bytearray(data)
    n = len(b)
    kind = rng.randrange(8)
    at = rng.randrange(8, n)
    if kind == 0:  # flipped bits
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(8, n)
            b[i] ^= 1 << rng.randrange(8)
    elif kind == 1:  # an overwritten stretch
        k = rng.randint(1, 4096)
        b[at:at + k] = bytes(rng.randrange(256) for _ in range(min(k, n - at)))
    elif kind == 2:  # a zeroed stretch
        b[at:at + rng.randint(1, 20000)] = bytes(min(20000, n - at))
    elif kind == 3:  # inserted garbage
        b[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 3000)))
    elif kind == 4:  # a deleted stretch
        del b[at:at + rng.randint(1, 5000)]
    elif kind == 5:  # cut
        del b[at:]
    elif kind == 6:  # a record length set huge or small (framing lost)
        b[at:at + 8] = struct.pack("<Q", rng.choice([2 ** 63, 2 ** 40, 0, 7, n]))[:max(0, min(8, n - at))]
    else:  # a stretch duplicated (a record written twice)
        k = rng.randint(9, 30000)
        b[at:at] = b[at:at + k]
    return bytes(b)


def _commands(f: Path, out: Path, seed: Path, plots: bool) -> list[list]:
    cmds = [["log", "info", f], ["log", "info", f, "--json"], ["log", "recover", f, "-o", out / "fixed.mcap"],
            ["log", "export", f, "--csv", out / "csv"], ["log", "compare", f, seed, "--json"],
            ["log", "layout", f, "-o", out / "layout.json"], ["log", "import", f, "-o", out / "imp.mcap"],
            ["report", f, "-o", out / "report.html"]]
    if plots:
        cmds += [["log", "plot", f, "-o", out / "p.png"],
                 ["log", "plot", f, "--view", "tracking", "-o", out / "t.png"],
                 ["log", "plot", f, "--view", "spectra", "-o", out / "s.png"]]
    return cmds


def _fuzz(bench, tmp_path, seeds, n: int) -> None:
    from bench.recording.reader import Log

    failures = []
    for name, data in seeds.items():
        seed = tmp_path / f"{name}_seed.mcap"
        seed.write_bytes(data)
        rng = random.Random(f"mcap-{name}")
        for i in range(n):
            folder = tmp_path / f"{name}{i}"
            folder.mkdir()
            f = folder / "mutant.mcap"
            f.write_bytes(mutate(data, rng))
            for args in _commands(f, folder, seed, plots=i % 3 == 0):
                out = bench(args)
                failures += [f"{name} mutant {i}: {p}" for p in outcome_problems(out)]
                if args[1] == "recover" and out.code == 0:
                    fixed = Log(folder / "fixed.mcap")  # a recovered result reads back whole
                    if not fixed.complete:
                        failures.append(f"{name} mutant {i}: recovered file is not complete")
    assert not failures, "\n".join(failures[:3])


def test_seed_logs_work_with_every_command(bench, tmp_path, seeds):
    for name, data in seeds.items():
        f = tmp_path / f"{name}.mcap"
        f.write_bytes(data)
        (tmp_path / name).mkdir()
        for args in _commands(f, tmp_path / name, f, plots=True):
            out = bench(args)
            if args[1] == "import":  # an MCAP of bench's own is no ROS 2 bag: refused cleanly
                assert out.code == 2 and not outcome_problems(out), out
            elif args[1] == "plot" and "tracking" in args and name == "flight":
                assert out.code == 2 and "no setpoint/response pairs" in out.stderr, out
            else:
                assert out.code == 0, out


def test_mutated_logs_fail_cleanly_or_recover(bench, tmp_path, seeds):
    _fuzz(bench, tmp_path, seeds, FAST)


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("BENCH_FUZZ_LARGE") != "1", reason="large budget: BENCH_FUZZ_LARGE=1")
def test_mutated_logs_large_budget(bench, tmp_path, seeds):
    _fuzz(bench, tmp_path, seeds, LARGE)
