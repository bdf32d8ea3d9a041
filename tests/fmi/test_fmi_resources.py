"""FMU extraction is bounded, and a killed run's folders are reaped safely.

Reproduces both failures: a 3 MB FMU that unpacks to 3 GiB (now refused before anything is
written), and a SIGKILLed run leaving its ``bench-fmu-*`` folder behind (now removed by the next
bench process, while a live run's folder stays).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from bench.blocks.fmu import FMUBlock
from bench.blocks.fmu_build import ensure_fmu
from bench.cli import main
from bench.cosim.master import Master
from bench.cosim.system import System
from bench.errors import ConfigError, FMUError
from bench.fmi import Limits, open_fmu, safe_extract
from bench.fmi.scratch import LOCK, PREFIX, Scratch, reap

# the hostile archives live with the fuzz suite
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fuzz"))
import fmu_mutants  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
FMUS = ROOT / "fmus"


@pytest.fixture(scope="module")
def lag():
    return ensure_fmu(FMUS / "lag.fmu")


@pytest.fixture(scope="module")
def bomb(lag, tmp_path_factory):
    return fmu_mutants.bomb(lag, tmp_path_factory.mktemp("bomb") / "bomb.fmu")


@pytest.fixture
def tmpdir_root(tmp_path, monkeypatch):
    """The temp folder of this process (and of its children) under tmp_path."""
    root = tmp_path / "tmp"
    root.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(root))
    monkeypatch.setenv("TMPDIR", str(root))
    return root


def test_a_3_mb_fmu_that_unpacks_to_3_gib_is_refused_before_writing(bomb, tmp_path):
    assert bomb.stat().st_size < 4_000_000
    dest = tmp_path / "out"
    dest.mkdir()
    with pytest.raises(FMUError, match=r"bomb\.fmu: refusing to extract: it unpacks to 3\.0 GiB, "
                                       r"more than the limit of 1\.0 GiB \(BENCH_FMU_MAX_UNPACKED\)"):
        safe_extract(bomb, dest)
    assert list(dest.rglob("*")) == []  # not even the small entries


def test_bomb_through_the_cli_is_one_line_and_leaves_nothing(bomb, tmpdir_root, capsys):
    assert main(["fmu", "info", str(bomb)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert re.search(r"bomb\.fmu: refusing to extract: it unpacks to 3\.0 GiB", err)
    assert list(tmpdir_root.iterdir()) == []


def test_limits_are_configurable(lag, tmp_path, monkeypatch):
    small = fmu_mutants.bomb(lag, tmp_path / "small.fmu", size=32 << 20)
    block = FMUBlock("lag", small, start={"u": 1.0})  # 32 MiB is within the default
    assert Master(System(step_s=1e-3).add(block)).run(0.01)["lag.y"][-1] > 0
    monkeypatch.setenv("BENCH_FMU_MAX_UNPACKED", "16MiB")
    with pytest.raises(FMUError, match=r"small\.fmu: refusing to extract: it unpacks to 32\.0 MiB, "
                                       r"more than the limit of 16\.0 MiB"):
        open_fmu(small)
    monkeypatch.delenv("BENCH_FMU_MAX_UNPACKED")
    many = fmu_mutants.many_files(lag, tmp_path / "many.fmu", 50)
    n = 50 + len(fmu_mutants.entries_of(lag))
    open_fmu(many).close()
    monkeypatch.setenv("BENCH_FMU_MAX_FILES", "20")
    with pytest.raises(FMUError, match=rf"many\.fmu: refusing to extract: {n} entries, more than "
                                       r"the limit of 20 \(BENCH_FMU_MAX_FILES\)"):
        open_fmu(many)
    assert Limits.from_env({"BENCH_FMU_MAX_UNPACKED": "2GB", "BENCH_FMU_MAX_FILES": "7"}) == \
        Limits(2_000_000_000, 7)


@pytest.mark.parametrize("env, value, pattern", [
    ("BENCH_FMU_MAX_UNPACKED", "lots", r"BENCH_FMU_MAX_UNPACKED: expected a size such as"),
    ("BENCH_FMU_MAX_UNPACKED", "-1GB", r"expected a size"),
    ("BENCH_FMU_MAX_FILES", "0", r"BENCH_FMU_MAX_FILES: expected a whole number >= 1, got '0'"),
])
def test_bad_limit_settings_are_one_line_errors(lag, monkeypatch, capsys, env, value, pattern):
    monkeypatch.setenv(env, value)
    with pytest.raises(ConfigError, match=pattern):
        Limits.from_env()
    assert main(["fmu", "info", str(lag)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(pattern, err)


def test_an_entry_that_lies_about_its_size_writes_no_more_than_it_declared(lag, tmp_path):
    stream, crc = fmu_mutants.zeros_deflated(64 << 20)
    liar = fmu_mutants.write_zip(tmp_path / "liar.fmu", fmu_mutants.entries_of(lag)
                                 + [("resources/zeros.bin", 8, crc, stream, 1024)])
    dest = tmp_path / "out"
    dest.mkdir()
    with pytest.raises(FMUError, match=r"liar\.fmu: corrupt archive entry 'resources/zeros\.bin'"):
        safe_extract(liar, dest)
    assert (dest / "resources" / "zeros.bin").stat().st_size <= 1024


# -- scratch folders after a kill --------------------------------------------------------------
HOLDER = """
import os, signal, sys
from bench.fmi import open_fmu
archive = open_fmu(sys.argv[1])
print(archive.directory, flush=True)
if sys.argv[2] == "kill":
    os.kill(os.getpid(), signal.SIGKILL)
sys.stdin.readline()
"""


def test_a_killed_runs_folder_is_reaped_by_the_next_run_and_a_live_one_is_not(lag, tmpdir_root):
    env = {**os.environ, "TMPDIR": str(tmpdir_root)}
    killed = subprocess.run([sys.executable, "-c", HOLDER, str(lag), "kill"], cwd=ROOT, env=env,
                            capture_output=True, text=True, timeout=120)
    assert killed.returncode == -9
    dead = Path(killed.stdout.strip())
    assert dead.parent == tmpdir_root and dead.name.startswith(PREFIX)
    assert (dead / "modelDescription.xml").is_file()  # the finding: left behind by SIGKILL
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(lag), "hold"], cwd=ROOT, env=env,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        live = Path(holder.stdout.readline().strip())
        assert live.is_dir()
        nxt = subprocess.run([sys.executable, "-m", "bench.cli", "fmu", "info", str(lag), "--json"],
                             cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
        assert nxt.returncode == 0, nxt.stderr
        assert not dead.exists()            # reaped by the next run
        assert (live / "modelDescription.xml").is_file()  # a live run's folder is never touched
        assert sorted(p.name for p in tmpdir_root.iterdir()) == [live.name]  # the next run's own: gone
    finally:
        holder.stdin.close()
        holder.wait(timeout=60)
    assert not live.exists()  # removed by its owner at exit


def test_reap_removes_only_folders_it_can_prove_dead(tmpdir_root):
    mine = Scratch.create()
    dead = tmpdir_root / f"{PREFIX}dead"
    dead.mkdir()
    (dead / LOCK).write_text("12345\n")  # a lock file nobody holds: its owner died
    lockless = tmpdir_root / f"{PREFIX}old-version"
    lockless.mkdir()  # no lock file: not ours to judge
    other = tmpdir_root / "someone-else"
    other.mkdir()
    (other / LOCK).write_text("")
    assert reap(tmpdir_root) == [dead]
    assert mine.path.is_dir() and lockless.is_dir() and other.is_dir()
    mine.remove()
    assert not mine.path.exists()
