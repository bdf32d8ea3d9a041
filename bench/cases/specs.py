"""The spec table (``testcases/specs.yaml``) and checking metrics against it.

Usage: ``row = load_spec_table().rows["roll_lqg"]``; ``check(row, metrics.as_dict())`` gives one
:class:`SpecResult` per bound.

A spec is a bound on one metric of :class:`bench.cases.metrics.StepMetrics`.  A range
``{min, max}`` passes when the value is <= ``max``; a value below ``min`` passes with a note
(docs/design.md: Table 5's settling "0.7~1 s" is an upper bound the design must meet, the lower bound
only says how fast the paper aimed).  A missing value (the response never settled) fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator

from bench.errors import ConfigError
from bench.resources import shipped
from bench.yamlio import bounded

#: a spec limit: finite, any sign (metrics are times, percentages and normalised efforts)
Limit = bounded(-1e9, 1e9)

#: the spec table bench ships (the repository's ``testcases/specs.yaml``)
DEFAULT_SPECS = shipped("testcases/specs.yaml")

#: metrics a spec may bound (keys of StepMetrics)
METRICS = ("settling_time_s", "rise_time_s", "overshoot_pct", "undershoot_pct", "control_effort",
           "effort_variation", "saturation_fraction", "saturation_longest_s")


class Bound(BaseModel):
    """``max`` (required unless ``min`` alone) and optional ``min`` for a metric."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    min: Limit | None = None
    max: Limit | None = None

    @model_validator(mode="after")
    def _one(self):
        if self.min is None and self.max is None:
            raise ValueError("give max, min or both")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"min {self.min} is above max {self.max}")
        return self


class SpecRow(BaseModel):
    """One row of the spec table (limits per metric, the command limit, where it comes from)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    source: str = "ours"
    settling_time_s: Bound | None = None
    rise_time_s: Bound | None = None
    overshoot_pct: Bound | None = None
    undershoot_pct: Bound | None = None
    control_effort: Bound | None = None
    effort_variation: Bound | None = None
    saturation_fraction: Bound | None = None
    saturation_longest_s: Bound | None = None
    command_limit: bounded(0.0, 1e3, low_open=True) | None = None
    settling_abs_tol: bounded(0.0, 1e3) = Field(0.0, description="absolute floor of the settling "
                                                "band [unit of the response]")

    def bounds(self) -> dict[str, Bound]:
        """The metrics this row bounds, and their bounds."""
        return {m: getattr(self, m) for m in METRICS if getattr(self, m) is not None}


class Tolerance(BaseModel):
    """Drift tolerance: a change is drift when |Δ| > max(abs, rel·|baseline|)."""

    model_config = ConfigDict(extra="forbid")
    abs: bounded(0.0, 1e9) = 0.0
    rel: bounded(0.0, 1e3) = 0.0

    def allows(self, baseline: float, value: float) -> bool:
        """``value`` is within the tolerance of ``baseline`` (1e-12 slack for rounding)."""
        return abs(value - baseline) <= max(self.abs, self.rel * abs(baseline)) + 1e-12


class SpecTable(BaseModel):
    """The spec table file: rows by name, and the drift tolerance of each metric."""

    model_config = ConfigDict(extra="forbid")
    version: int = 1
    rows: dict[str, SpecRow]
    drift: dict[str, Tolerance] = Field(default_factory=dict)


def load_spec_table(path: str | Path | None = None) -> SpecTable:
    """Read and validate the spec table (default: the shipped ``testcases/specs.yaml``)."""
    from bench.yamlio import load_yaml, validate

    p = Path(path) if path else DEFAULT_SPECS
    return validate(SpecTable, load_yaml(p), source=str(p))


@dataclass
class SpecResult:
    """The verdict of one spec."""

    name: str
    metric: str
    value: float | None
    min: float | None
    max: float | None
    verdict: str  # "pass" | "fail"
    note: str = ""

    def as_dict(self) -> dict:
        """Plain JSON types, as the result file lists specs."""
        return dict(self.__dict__)



def limit_text(spec: dict) -> str:
    """``0.7~1``, ``<= 5``, ``>= 2`` (or ``-``) for a spec result dict (``min``/``max``, or ``limit``)."""
    if spec.get("limit") is not None:
        return str(spec["limit"])
    lo, hi = spec.get("min"), spec.get("max")
    if lo is not None and hi is not None:
        return f"{lo:g}~{hi:g}"
    if hi is not None:
        return f"<= {hi:g}"
    if lo is not None:
        return f">= {lo:g}"
    return "-"


def check(row: SpecRow, metrics: dict[str, float | None], *, row_name: str = "") -> list[SpecResult]:
    """Check every bound of ``row`` against ``metrics`` (a StepMetrics dict)."""
    out = []
    for metric, b in row.bounds().items():
        if metric not in metrics:
            raise ConfigError(f"spec row {row_name!r}: metric {metric!r} was not measured")
        v = metrics[metric]
        name = f"{row_name}.{metric}" if row_name else metric
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            note = "never settled inside the band" if metric == "settling_time_s" else "not measured"
            out.append(SpecResult(name, metric, None, b.min, b.max, "fail", note))
            continue
        ok, note = True, ""
        if b.max is not None and v > b.max:
            ok = False
        if b.min is not None and v < b.min:
            if b.max is None:
                ok = False
            else:
                note = f"below the lower bound {b.min:g} (faster than the paper aimed; not a failure)"
        out.append(SpecResult(name, metric, float(v), b.min, b.max, "pass" if ok else "fail", note))
    return out
