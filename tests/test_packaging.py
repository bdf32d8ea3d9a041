"""bench installed from its wheel, in a fresh environment outside the checkout (issue 16).

The wheel is built from a copy of the checkout's files (the build writes ``build/`` and
``*.egg-info`` next to the sources, which must not happen in the checkout), installed into a new
venv, and used from a folder that knows nothing of the repository: ``bench init ws`` then
``bench run cases/roll_lqg.yaml`` in it.  The new venv sees this environment's site-packages for
the dependencies only (no network), never the checkout's ``bench``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, **kw)


@pytest.fixture(scope="module")
def venv(tmp_path_factory) -> Path:
    """A new venv that sees this environment's packages (setuptools, pip, the dependencies) but
    not bench: a path entry's .pth files -- among them the editable checkout's finder -- are not
    processed, so ``import bench`` fails there until the wheel is installed."""
    env = tmp_path_factory.mktemp("venv")
    assert _run([sys.executable, "-m", "venv", "--without-pip", str(env)]).returncode == 0
    py = env / "bin" / "python"
    site = _run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip()
    Path(site, "_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    fresh = _run([str(py), "-c", "import bench"], cwd=tmp_path_factory.getbasetemp())
    assert fresh.returncode != 0, "bench must not be importable before its wheel is installed"
    return env


@pytest.fixture(scope="module")
def wheel(tmp_path_factory, venv) -> Path:
    """The wheel, built as a fresh environment builds it: by the new venv, where bench is not
    importable (a build hook that imports bench fails here as it does on a clean machine)."""
    src = tmp_path_factory.mktemp("src")
    listed = _run(["git", "-C", str(ROOT), "ls-files", "-z", "--cached", "--others", "--exclude-standard"])
    assert listed.returncode == 0, listed.stderr
    for rel in filter(None, listed.stdout.split("\0")):
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    dist = tmp_path_factory.mktemp("dist")
    built = _run([str(venv / "bin" / "python"), "-m", "pip", "wheel", "-q", "--no-deps",
                  "--no-build-isolation", "-w", str(dist), str(src)], cwd=dist)
    assert built.returncode == 0, built.stderr[-3000:]
    (whl,) = dist.glob("bench-*.whl")
    inst = _run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--no-deps", str(whl)], cwd=dist)
    assert inst.returncode == 0, inst.stderr[-3000:]
    return whl


def test_wheel_carries_bench_only_with_its_shipped_files(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"bench", f"{wheel.name.split('-')[0]}-{wheel.name.split('-')[1]}.dist-info"}
    for needed in ("bench/_shipped/fmus/common/core.c", "bench/_shipped/fmus/common/fmi3.c",
                   "bench/_shipped/fmus/common/stepper.c", "bench/_shipped/fmus/quadrotor/model.c",
                   "bench/_shipped/fmus/quadrotor/modelDescription.xml",
                   "bench/_shipped/fmus/quadrotor/params.yaml", "bench/_shipped/testcases/specs.yaml",
                   "bench/_shipped/controllers/roll_lqg.yaml", "bench/plants/friction.c"):
        assert needed in names, needed
    assert not any("truthsim" in n or n.startswith("benchmarks/") for n in names)


def test_installed_bench_inits_a_workspace_and_flies_its_roll_case(venv, wheel, tmp_path):
    bench = venv / "bin" / "bench"
    env = {k: v for k, v in os.environ.items() if k != "BENCH_LOG_DIR"}  # the default: ./logs
    where = _run([str(venv / "bin" / "python"), "-c", "import bench; print(bench.__file__)"],
                 cwd=tmp_path, env=env)
    assert Path(where.stdout.strip()).is_relative_to(venv), where.stdout + where.stderr
    init = _run([str(bench), "init", "ws"], cwd=tmp_path, env=env)
    assert init.returncode == 0, init.stderr
    ws = tmp_path / "ws"
    assert {p.name for p in ws.iterdir()} >= {"README.md", "vehicle.yaml", "specs.yaml", "cases",
                                              "controllers"}
    run = _run([str(bench), "run", "cases/roll_lqg.yaml"], cwd=ws, env=env)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "PASS" in run.stderr
    assert (ws / "logs" / "roll_lqg.mcap").stat().st_size > 10_000
    assert (ws / "logs" / "roll_lqg.json").is_file()
    again = _run([str(bench), "init", "ws"], cwd=tmp_path, env=env)
    assert again.returncode == 2 and "empty folder" in again.stderr and len(again.stderr.splitlines()) == 1


def test_installed_bench_builds_a_users_fmu_with_the_shipped_framework(venv, wheel, tmp_path):
    """`bench fmu build` from a wheel: the FMI framework's C sources come from the package."""
    shutil.copytree(ROOT / "fmus" / "lag", tmp_path / "lag")
    built = _run([str(venv / "bin" / "bench"), "fmu", "build", "lag", "--json"], cwd=tmp_path)
    assert built.returncode == 0, built.stderr[-3000:]
    for name in ("lag.fmu", "lag.fmi3.fmu"):
        assert zipfile.ZipFile(tmp_path / name).testzip() is None
    info = _run([str(venv / "bin" / "bench"), "fmu", "info", "lag.fmu", "--json"], cwd=tmp_path)
    assert info.returncode == 0 and json.loads(info.stdout)["model_name"] == "lag", info.stdout
