"""The outcome of one case run, as written to ``logs/<case>.json`` and collected by the regression.

Usage: ``result = run_case("cases/roll_lqg.yaml")``; ``result.write(path)``,
``CaseResult.from_dict(json.loads(text))``, ``sys.exit(result.exit_code)``.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

from bench.errors import OutputError


@dataclass
class CaseResult:
    """Everything a reviewer (or the nightly job) needs about one case run.

    Attributes
    ----------
    verdict : str
        ``"pass"`` when every spec passed, ``"fail"`` when one failed, ``"error"`` when the run broke.
    expect : str
        What the case declares (``"pass"`` or ``"fail"``).
    ok : bool
        The expectation held (pass expected and passed, or fail expected and failed).
    specs : list of dict
        One :class:`bench.cases.specs.SpecResult` dict per spec.
    events : list of dict
        :class:`bench.cases.metrics.StepMetrics` dicts, one per step event, with ``signal``.
    metrics : dict
        The metrics the specs were checked on (first step event), flat ``{metric: value}``.
    """

    case: str
    file: str
    verdict: str
    expect: str = "pass"
    reason: str | None = None
    ok: bool = False
    specs: list[dict] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    metrics: dict = field(default_factory=dict)
    variants: dict = field(default_factory=dict)
    spec_row: str | None = None
    sim_time_s: float = 0.0
    wall_s: float = 0.0
    record: str | None = None
    error: str | None = None
    definition_version: str = ""
    bench_version: str = ""
    stopped_by: str | None = None

    def as_dict(self) -> dict:
        """Plain JSON types, the fields of the result file."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "CaseResult":
        """The result of a result file's mapping (unknown keys of other versions ignored)."""
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})

    def write(self, path: str | Path) -> Path:
        """Write the result JSON atomically (a temporary file in the same folder, renamed over
        ``path``): a reader sees the old file or the whole new one, never a part.

        Raises
        ------
        OutputError
            The folder or file cannot be written (disk full, permissions); nothing is left.
        """
        p = Path(path)
        text = json.dumps(self.as_dict(), indent=2, allow_nan=False, default=_plain) + "\n"
        tmp = None
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, p)
        except OSError as exc:
            if tmp is not None:
                Path(tmp).unlink(missing_ok=True)
            raise OutputError(f"{p}: cannot write the result: {exc.strerror or exc}") from None
        return p

    @property
    def exit_code(self) -> int:
        """0 as expected, 1 a spec or expectation failed, 2 an error (docs/design.md)."""
        if self.verdict == "error":
            return 2
        return 0 if self.ok else 1


def _plain(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return str(v)
