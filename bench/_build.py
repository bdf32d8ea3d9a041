"""Build hook (``pyproject.toml``: ``[tool.setuptools.cmdclass]``): puts the shipped files in a wheel.

The files listed in :data:`bench.resources.SHIPPED` live in the repository's top-level folders;
this copies them into ``bench/_shipped/`` of the build, so a wheel carries them and nothing is kept
twice in the repository.  An editable install copies nothing (it reads the repository).

Decisions
---------
setuptools loads this file by its path while bench itself is not importable yet (a fresh
environment), so it imports nothing of bench: it reads :data:`SHIPPED` from ``resources.py``
beside it, which imports only the standard library.
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

from setuptools.command.build_py import build_py

_spec = importlib.util.spec_from_file_location("_bench_resources", Path(__file__).with_name("resources.py"))
_resources = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_resources)
SHIPPED = _resources.SHIPPED


class BuildPy(build_py):
    """``build_py`` that also copies the shipped data files."""

    def run(self):
        super().run()
        if self.editable_mode:
            return
        target = Path(self.build_lib) / "bench" / "_shipped"
        for folder, patterns in SHIPPED.items():
            for pattern in patterns:
                for src in sorted(Path(folder).glob(pattern)):
                    dst = target / folder / src.name
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(src, dst)
