"""The user's folder as bench's workspace: where a case's files, spec table and logs are.

Usage::

    from bench.workspace import resolve, spec_table_file, log_dir, log_file
    resolve("../controllers/roll_lqg.yaml", "cases/roll_lqg.yaml")   # relative to the case file
    spec_table_file("cases/roll_lqg.yaml")       # the first specs.yaml up from the case, else shipped
    log_file("cases/roll_lqg.yaml", ".mcap")     # ./logs/roll_lqg.mcap (or --log-dir, BENCH_LOG_DIR)

Decisions
---------
* A relative path in a case resolves from the case file's folder, nothing else: a case folder can be
  copied anywhere with its neighbours and means the same thing.
* Logs go to ``./logs`` of the current directory (``--log-dir`` or ``$BENCH_LOG_DIR`` choose
  another folder).  A log is named after the case *file* (its stem), not its ``name:``, so two copies
  of a case with the same ``name:`` do not overwrite each other's log.  A case's ``record:`` may
  choose another file name, but only inside the log folder: a file a user is given must not make
  bench write anywhere else.
"""

from __future__ import annotations

import os
import re
import subprocess
from functools import lru_cache
from pathlib import Path

from bench.errors import ConfigError
from bench.resources import shipped

#: a name that may become part of a file name (no separators, no leading dot, bounded)
SAFE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}")


def resolve(path: str | os.PathLike, case_file: str | os.PathLike) -> Path:
    """Resolve ``path`` as written in ``case_file``: absolute, or relative to the case file's folder."""
    p = Path(path)
    return p if p.is_absolute() else Path(os.path.normpath(Path(case_file).resolve().parent / p))


def spec_table_file(start: str | os.PathLike) -> Path:
    """The spec table a case file (or a folder of cases) uses: the first ``specs.yaml`` in its folder
    or above it (not beyond the enclosing git repository), else the one bench ships."""
    folder = Path(start).resolve()
    folder = folder if folder.is_dir() else folder.parent
    for base in (folder, *folder.parents):
        if (base / "specs.yaml").is_file():
            return base / "specs.yaml"
        if (base / ".git").exists():
            break
    return shipped("testcases/specs.yaml")


#: ``--log-dir`` of every command that writes logs
LOG_DIR_HELP = "Log folder (default: ./logs, or $BENCH_LOG_DIR)."


def log_dir(override: str | os.PathLike | None = None) -> Path:
    """The log folder: ``override`` (``--log-dir``), else ``$BENCH_LOG_DIR``, else ``./logs``."""
    chosen = override or os.environ.get("BENCH_LOG_DIR") or "logs"
    return Path(chosen).resolve()


def log_file(case_file: str | os.PathLike, suffix: str, *, name: str | None = None,
             folder: str | os.PathLike | None = None, field: str = "record") -> Path:
    """``<log folder>/<name or the case file's stem><suffix>``, checked to stay inside the folder.

    Raises
    ------
    ConfigError
        ``name`` (the case's ``field``) is not a plain file name (a path separator, ``..``, a
        leading dot, a NUL, too long).
    """
    stem = name if name is not None else Path(case_file).stem
    check_name(stem, field=field, source=str(case_file))
    return log_dir(folder) / f"{stem}{suffix}"


@lru_cache(maxsize=64)  # one git process per folder, not per case of a regression
def git_revision(folder: str | os.PathLike) -> str | None:
    """The short git revision of the repository holding ``folder`` (a workspace), if any."""
    try:
        out = subprocess.run(["git", "-C", str(folder), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else None


def check_name(name: str, *, field: str, source: str) -> str:
    """``name`` if it is safe as (part of) a file name, else a one-line :class:`ConfigError`."""
    if not SAFE_NAME.fullmatch(name) or ".." in name:
        shown = name if len(name) <= 60 else name[:57] + "..."
        raise ConfigError(f"{source}: {field}: expected a plain file name (letters, digits, _ . + -; "
                          f"no folders, at most 100 characters), got {shown!r}")
    return name


#: the starter cases ``bench init`` writes (one per axis), from the shipped test cases
STARTER_CASES = ("roll_lqg", "pitch_lqg", "yaw_lqg", "altitude_lqg")

_README = """# bench workspace

Written by `bench init`. Every path in a case is relative to the case file.

| file | what it is |
|---|---|
| `vehicle.yaml` | the vehicle (the paper's quadrotor, Hong et al. 2023 Sec. 3.1); edit it to fly yours |
| `specs.yaml` | the spec table the cases are checked against (Table 5 of the paper) |
| `controllers/` | one controller per axis (LQG servos with their Kalman filters) |
| `cases/` | one test case per axis, flown on the shipped quadrotor FMU (`bench:quadrotor.fmu`) |
| `logs/` | MCAP logs and result JSON, written by the runs |

```bash
bench run cases/roll_lqg.yaml          # one case: its spec table, exit 0 when it meets its expectation
bench regress cases/                   # every case, JUnit with --junit, HTML in logs/regression.html
bench log plot logs/roll_lqg.mcap -o roll.png
```
"""


def init_workspace(folder: str | os.PathLike) -> list[Path]:
    """Write a starter workspace into ``folder`` (created; must be empty if it exists).

    Returns the files written.  The cases fly the shipped FMU with the workspace's own vehicle file,
    so the workspace runs as it is and every file in it is the user's to edit.

    Raises
    ------
    ConfigError
        ``folder`` exists and is not an empty folder (nothing is overwritten).
    """
    root = Path(folder)
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        raise ConfigError(f"{root}: expected a new or empty folder for the workspace, "
                          "found existing files (nothing was written)")
    texts = {"README.md": _README,
             "vehicle.yaml": shipped("fmus/quadrotor/params.yaml").read_text(encoding="utf-8"),
             "specs.yaml": shipped("testcases/specs.yaml").read_text(encoding="utf-8")}
    for name in STARTER_CASES:
        texts[f"controllers/{name}.yaml"] = shipped(f"controllers/{name}.yaml").read_text(encoding="utf-8")
        texts[f"cases/{name}.yaml"] = _starter_case(shipped(f"testcases/{name}.yaml"))
    written = []
    for rel, text in texts.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written


def _starter_case(path: Path) -> str:
    """A shipped case rewritten to fly the shipped FMU with the workspace's vehicle file."""
    lines = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.strip().startswith("fmu: ../fmus/quadrotor.fmu"):
            indent = line[: len(line) - len(line.lstrip())]
            lines += [f"{indent}fmu: bench:quadrotor.fmu       # shipped with bench, built on first use",
                      f"{indent}params: ../vehicle.yaml"]
        else:
            lines.append(line.replace("fmus/quadrotor/params.yaml", "../vehicle.yaml"))
    if not any("bench:quadrotor.fmu" in line for line in lines):
        raise ConfigError(f"{path}: a starter case must fly ../fmus/quadrotor.fmu")  # a packaging bug
    return "\n".join(lines) + "\n"
