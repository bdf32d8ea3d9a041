"""Files bench ships beside its code, and the folder where it keeps what it builds.

Usage::

    from bench.resources import shipped, cache_dir
    shipped("testcases/specs.yaml")          # the default spec table
    shipped("fmus/common")                   # the C framework the FMUs are built with
    cache_dir("fmus")                        # where on-demand builds go (created)

Decisions
---------
Every shipped file exists once, in the repository's top-level folders (``fmus/``, ``testcases/``,
``controllers/``), which are what an engineer opens and edits.  A wheel carries copies made when it
is built (``bench/_build.py`` copies :data:`SHIPPED` into ``bench/_shipped/``); an editable checkout
has no copies and reads the repository's folders directly, so an edit there is seen at once.
Built artefacts (FMUs of shipped models, compiled helpers, cached gains) go to a user cache
folder, never beside the package: site-packages may be read-only and is shared by every user.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

#: repository folder -> file patterns that a wheel carries (and ``bench init`` may copy)
SHIPPED: dict[str, tuple[str, ...]] = {
    "fmus/common": ("*.c", "*.h"),
    "fmus/quadrotor": ("*.c", "*.h", "*.xml", "params.yaml"),
    "testcases": ("specs.yaml", "roll_lqg.yaml", "pitch_lqg.yaml", "yaw_lqg.yaml",
                  "altitude_lqg.yaml"),
    "controllers": ("roll_lqg.yaml", "pitch_lqg.yaml", "yaw_lqg.yaml", "altitude_lqg.yaml"),
}



def shipped(relpath: str) -> Path:
    """Path of a shipped file or folder, e.g. ``"fmus/quadrotor/params.yaml"``.

    The wheel's copy (``bench/_shipped/``) when bench is installed from a wheel, else the
    repository's own file (an editable checkout, whose package folder sits in the repository).
    """
    top = relpath.split("/")[0]
    if not any(key.split("/")[0] == top for key in SHIPPED):
        raise KeyError(f"{relpath!r} is not among the files bench ships ({', '.join(SHIPPED)})")
    package = Path(str(files("bench")))
    inside = package / "_shipped"
    return (inside if inside.is_dir() else package.parent) / relpath


def cache_dir(*parts: str) -> Path:
    """A folder under the user cache (``$BENCH_CACHE_DIR``, else ``$XDG_CACHE_HOME/bench``, else
    ``~/.cache/bench``), created if missing."""
    root = os.environ.get("BENCH_CACHE_DIR")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = str(Path(xdg) / "bench") if xdg else str(Path.home() / ".cache" / "bench")
    path = Path(root).joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path
