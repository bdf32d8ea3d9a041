"""The outcome of one case run, as written to ``logs/<case>.json`` and collected by the regression."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path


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
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "CaseResult":
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})

    def write(self, path: str | Path) -> Path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(self.as_dict(), indent=2, allow_nan=False, default=_plain) + "\n")
        return p

    @property
    def exit_code(self) -> int:
        if self.verdict == "error":
            return 2
        return 0 if self.ok else 1


def _plain(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return str(v)
