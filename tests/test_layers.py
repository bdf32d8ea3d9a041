"""The layers of docs/design.md hold: an import that goes up a layer fails the lint step.

``lint-imports`` (import-linter) checks the contract in ``pyproject.toml`` on the real tree, and on a
temporary copy of the package with one planted upward import, where it must fail and name it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).parent / "lint-imports"

pytestmark = pytest.mark.skipif(not LINT.exists(),
                                reason="import-linter is not installed (pip install -e '.[test]')")


def _lint(root: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(root)}  # the copy's bench, before the editable checkout
    return subprocess.run([str(LINT), "--config", str(root / "pyproject.toml"), "--no-cache"], cwd=root,
                          env=env, capture_output=True, text=True, timeout=300)


def test_the_tree_keeps_its_layers():
    out = _lint(ROOT)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    assert "1 kept, 0 broken" in out.stdout


@pytest.mark.parametrize("module, planted", [
    ("bench/cosim/master.py", "import bench.cases.runner"),          # the core reaching up to cases
    ("bench/errors.py", "from bench.hil import session"),            # the bottom reaching the top
    ("bench/cases/build.py", "from bench.diagnose import core"),     # cases reaching an area
])
def test_a_planted_upward_import_breaks_the_contract(tmp_path, module, planted):
    shutil.copytree(ROOT / "bench", tmp_path / "bench", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    target = tmp_path / module
    target.write_text(target.read_text() + f"\n{planted}  # planted by the test\n")
    out = _lint(tmp_path)
    assert out.returncode == 1, out.stdout[-3000:]
    assert "BROKEN" in out.stdout and planted.split()[1].split(".")[1] in out.stdout
