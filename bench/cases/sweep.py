"""Monte Carlo sweeps of a case (``bench sweep``): dispersed plants, pass probability, worst cases.

Usage: ``result = sweep("cases/roll_lqg.yaml", samples=200, workers=2)``; ``result.probability``
and its 95 % ``result.interval``; ``replay("cases/roll_lqg.yaml", result.worst[0]["seed"])``.

Each sample gets its own seed, ``base_seed * 1_000_003 + i`` — it draws the sample's parameters and
seeds the sensor noise — so any sample is re-run alone with ``bench sweep CASE --replay SEED``.

Default dispersions (ours): uniform ±20 % on the inertias, b_T and ω_m, and the command
delay uniform on the tick grid in 40–80 ms.  A case's ``dispersions:`` and ``--disperse`` replace
them per parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bench.cases.schema import Case, Dispersion, load_case
from bench.errors import ConfigError, nearest

DEFAULT_DISPERSIONS = {
    "ixx_kg_m2": Dispersion(uniform_rel=0.2),
    "iyy_kg_m2": Dispersion(uniform_rel=0.2),
    "izz_kg_m2": Dispersion(uniform_rel=0.2),
    "thrust_gain_n": Dispersion(uniform_rel=0.2),
    "motor_cutoff_rad_s": Dispersion(uniform_rel=0.2),
    "delay_s": Dispersion(uniform=(0.04, 0.08)),
}


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if n <= 0:
        raise ValueError("n must be positive")
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # at p = 0 (or 1) the bound is exactly 0 (or 1); the formula leaves a rounding residue
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def parse_dispersion(text: str) -> tuple[str, Dispersion]:
    """``NAME=uniform_rel:0.2`` | ``NAME=uniform:LO:HI`` | ``NAME=normal_rel:0.05``."""
    name, sep, spec = text.partition("=")
    kind, _, rest = spec.partition(":")
    try:
        if not sep or not name:
            raise ValueError
        if kind == "uniform":
            lo, hi = (float(x) for x in rest.split(":"))
            return name, Dispersion(uniform=(lo, hi))
        if kind in ("uniform_rel", "normal_rel"):
            return name, Dispersion(**{kind: float(rest)})
        raise ValueError
    except (ValueError, TypeError) as exc:
        detail = f": {exc}" if str(exc) else ""
        raise ConfigError(f"--disperse {text!r}: expected NAME=uniform_rel:R, NAME=uniform:LO:HI or "
                          f"NAME=normal_rel:S{detail}") from None


def draw(dispersions: dict[str, Dispersion], nominal: dict[str, float], rng: np.random.Generator,
         step_s: float) -> dict[str, float]:
    """One sample of every dispersed parameter (sorted by name so draws are reproducible)."""
    out = {}
    for name in sorted(dispersions):
        d = dispersions[name]
        nom = nominal[name]
        if d.uniform_rel is not None:
            v = nom * rng.uniform(1 - d.uniform_rel, 1 + d.uniform_rel)
        elif d.uniform is not None:
            v = rng.uniform(*d.uniform)
        else:
            v = nom * rng.normal(1.0, d.normal_rel)
        if name == "delay_s":  # random delays are drawn on the tick grid (docs/design.md)
            v = round(v / step_s) * step_s
        out[name] = float(v)
    return out


def sample_case(case: Case, nominal: dict[str, float], dispersions, seed: int) -> tuple[Case, dict]:
    """The case with one sample's parameters applied, and those parameters."""
    rng = np.random.default_rng(seed)
    values = draw(dispersions, nominal, rng, case.step_s)
    params = {k: v for k, v in values.items() if k != "delay_s"}
    plant = case.plant.model_copy(update={"overrides": {**case.plant.overrides, **params}})
    update = {"plant": plant, "record": False,
              "sensors": case.sensors.model_copy(update={"seed": seed % (2**31)})}
    if "delay_s" in values:
        update["delay_s"] = values["delay_s"]
    return case.model_copy(update=update), values


def run_sample(case_file: str, seed: int, dispersions: dict, nominal: dict) -> dict:
    """Worker: run one sample; returns seed, parameters, verdict, spec margin, metrics."""
    from bench.cases.runner import run_case
    from bench.errors import BenchError

    case = load_case(case_file)
    sampled, values = sample_case(case, nominal, {k: Dispersion(**v) for k, v in dispersions.items()}, seed)
    try:
        res = run_case(case_file, case=sampled, record=False, write_json=False)
    except BenchError as exc:  # a diverging sample (NaN) is a failed sample, not a broken sweep
        return {"seed": seed, "parameters": values, "verdict": "fail", "margin": math.inf,
                "metrics": {}, "error": str(exc)}
    margin = max((_margin(s) for s in res.specs), default=0.0)
    return {"seed": seed, "parameters": values, "verdict": res.verdict, "margin": margin,
            "metrics": res.metrics, "error": None}


def _margin(spec: dict) -> float:
    """value / max (> 1 fails); a missing value (never settled) is infinitely bad."""
    if spec["value"] is None:
        return math.inf
    if spec.get("max"):
        return spec["value"] / spec["max"]
    return 0.0


@dataclass
class SweepResult:
    """A sweep's summary: pass count and probability (Wilson interval), the worst samples, the
    dispersions used, the base seed and the wall-clock time [s]."""

    case: str
    samples: int
    passed: int
    probability: float
    interval: tuple[float, float]
    worst: list[dict] = field(default_factory=list)
    dispersions: dict = field(default_factory=dict)
    base_seed: int = 0
    wall_s: float = 0.0

    def as_dict(self) -> dict:
        """Plain JSON types (``bench sweep --json``)."""
        return dict(self.__dict__)


def nominal_values(case: Case, case_file) -> dict[str, float]:
    """The case's vehicle parameters by name (SI, as in the vehicle file) and its ``delay_s`` [s]."""
    from bench.cases.schema import resolve
    from bench.vehicle import load_vehicle

    v = load_vehicle(resolve(case.plant.params, case_file) if case.plant.params else None,
                     case.plant.overrides)
    nom = {k: float(x) for k, x in v.model_dump().items() if k != "delay_s"}
    axis = "roll" if case.axis == "position" else case.axis
    nom["delay_s"] = v.delay_s.model_dump()[axis] if case.delay_s == "paper" else float(case.delay_s)
    return nom


def sweep(case_file: str | Path, *, samples: int, seed: int = 0, workers: int = 1,
          scheduler=None, extra: dict[str, Dispersion] | None = None,
          worst: int = 5, progress=None) -> SweepResult:
    """Run ``samples`` dispersed copies of the case and summarise them."""
    import time

    from bench.cases.regression import parallel_map

    if samples < 1:
        raise ConfigError(f"--samples must be >= 1, got {samples}")
    case = load_case(case_file)
    disp = {**DEFAULT_DISPERSIONS, **case.dispersions, **(extra or {})}
    nominal = nominal_values(case, case_file)
    unknown = sorted(set(disp) - set(nominal))
    if unknown:
        raise ConfigError(f"{case_file}: cannot disperse {unknown[0]!r}{nearest(unknown[0], nominal)}; "
                          f"known: {', '.join(sorted(nominal))}")
    seeds = [seed * 1_000_003 + i for i in range(samples)]
    payload = {k: v.model_dump(exclude_none=True) for k, v in disp.items()}
    t0 = time.perf_counter()
    rows = parallel_map(run_sample, [(str(case_file), s, payload, nominal) for s in seeds],
                        workers=workers, scheduler=scheduler, progress=progress)
    passed = sum(r["verdict"] == "pass" for r in rows)
    lo, hi = wilson_interval(passed, samples)
    ranked = sorted(rows, key=lambda r: -r["margin"])
    return SweepResult(case=case.name, samples=samples, passed=passed, probability=passed / samples,
                       interval=(lo, hi), worst=ranked[:worst], dispersions=payload, base_seed=seed,
                       wall_s=time.perf_counter() - t0)


def replay(case_file: str | Path, sample_seed: int, *, extra: dict[str, Dispersion] | None = None):
    """Re-run the sample with seed ``sample_seed`` alone (recorded, like ``bench run``)."""
    from bench.cases.runner import run_case

    case = load_case(case_file)
    disp = {**DEFAULT_DISPERSIONS, **case.dispersions, **(extra or {})}
    sampled, values = sample_case(case, nominal_values(case, case_file), disp, sample_seed)
    sampled = sampled.model_copy(update={"record": f"{Path(case_file).stem}_seed{sample_seed}.mcap",
                                         "name": f"{case.name}_seed{sample_seed}"})
    return run_case(case_file, case=sampled), values
