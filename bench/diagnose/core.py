"""One diagnosis: replay, locate, explain, and the result the CLI prints.

:func:`diagnose` is the library entry point of ``bench diagnose``; :class:`Diagnosis` holds
everything the JSON output, the augmented card and the report need.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from bench.diagnose import locate
from bench.diagnose.fit import coordinates
from bench.diagnose.replay import Record, Replay, noise_sigma, prepare_record
from bench.diagnose.select import (
    EQUIVALENT,
    RELEVANCE_MIN,
    THRESHOLD,
    Candidate,
    Explanation,
    explain,
)
from bench.diagnose.structure import residual_structure
from bench.diagnose.uncertainty import profile_interval
from bench.diagnose.vehicle_core import FREE_RUN_S, diagnose_vehicle, headline, json_round
from bench.diagnose.vehicle_replay import lattice
from bench.errors import ConfigError, nearest
from bench.plants import lti
from bench.plants.cards import EffectSpec, ModelCard
from bench.plants.effects import CATALOGUE


@dataclass
class Diagnosis:
    """Result of :func:`diagnose` (see :meth:`to_json` for the stable output)."""

    card: ModelCard
    record: Record
    replay: Replay
    explanation: Explanation
    windows: list[dict]
    bands: list[dict]
    checks_before: dict
    checks_after: dict
    nrmse_before: float
    nrmse_after: float
    runtime_s: float
    cpu_s: float = 0.0
    #: fmu/python cards: how the linear model was obtained (source, linearize_s, states)
    model_info: dict | None = None
    #: 95 % profile interval of each found parameter (bench.diagnose.uncertainty)
    intervals: dict | None = None
    #: per output: the step its values lie on (the device rounds it), or None
    steps: list | None = None
    #: what is left after the best set (bench.diagnose.structure)
    structure: dict | None = None
    #: fit % per output, windowed and free run
    fit: dict | None = None
    #: free-run predictions (nominal, found), each (p, n_used)
    free_runs: tuple | None = None

    @property
    def verdict(self) -> str:
        if self.structure and self.structure.get("unexplained"):
            return "unexplained"
        if self.explanation.verdict == "no_missing_physics" and self.output_steps():
            return "mismatch"  # the only finding: the device rounds its output
        return self.explanation.verdict

    def output_steps(self) -> list[dict]:
        """Output quantisation the record shows (model-free: its values lie on a lattice)."""
        out = []
        for name, q in zip(self.record.output_names, self.steps or []):
            if q:
                out.append({"name": "quantization", "parameters": {"output": name, "step": json_round(q, 12)},
                            "delta_bic": None,
                            "evidence": {"summary": f"output {name} takes values on multiples of "
                                                    f"{q:.6g} only: the device rounds its output "
                                                    f"(its rounding error is counted as noise)",
                                         "ci95": None, "equivalent": [], "jointly_fitted_with": [],
                                         "label": f"quantization[output={name}]"}})
        return out

    def effect_dicts(self, cand: Candidate) -> list[dict]:
        ex = self.explanation
        out = []
        for name in cand.names:
            k = CATALOGUE[name].key
            ci = (self.intervals or {}).get(name) if cand is ex.best else None
            summary = _summary(name, cand, ex, ci, self.replay.base.get(name))
            if name == "pole_error":
                w = lti.nominal_pole(self.replay.model)
                summary += (f" -- a nominal parameter, not missing physics: the model's pole at "
                            f"{w:.4g} rad/s is at {w * cand.params[name]:.4g} rad/s")
            ev = {
                "summary": summary,
                "ci95": [json_round(ci[0], 9), json_round(ci[1], 9)] if ci else None,
                "heldout_gain_chi2": json_round(ex.heldout.get("gain_chi2", {}).get(name))
                if cand is ex.best else None,
                "equivalent": EQUIVALENT.get(name, []),
                "jointly_fitted_with": [n for n in cand.names if n != name],
            }
            if name in self.replay.base:
                ev["modelled"] = json_round(self.replay.base[name], 9)
            out.append({"name": name, "parameters": {k: json_round(cand.params[name], 9)},
                        "delta_bic": json_round(cand.member_delta_bic.get(name, cand.delta_bic)),
                        "evidence": ev})
        return out

    def to_json(self) -> dict:
        """The ``--json`` document (schema: docs/schemas/diagnose_output.schema.json)."""
        ex = self.explanation
        best = ex.best
        alts = [{"effects": self.effect_dicts(c), "delta_bic": json_round(c.delta_bic),
                 "bic_gap": json_round(c.score - best.score)} for c in ex.alternatives]
        table = sorted(ex.candidates, key=lambda c: c.bic)
        return {
            **headline(self, (self.effect_dicts(best) if best.names else []) + self.output_steps(),
                       alts),
            "windows": self.windows,
            "bands": self.bands,
            "candidates": [{"effects": list(c.names),
                            "parameters": {n: json_round(v, 9) for n, v in c.params.items()},
                            "delta_bic": json_round(c.delta_bic), "valid": c.valid,
                            "status": _status(c),
                            "relevance": {n: json_round(v, 6) for n, v in c.relevance.items()}}
                           for c in table],
            "residual_checks": {"before": self.checks_before, "after": self.checks_after},
            "dropped_on_heldout": ex.dropped,
            "negligible": {k: json_round(v, 6) for k, v in ex.negligible.items()},
            "model": {"name": self.card.name, "kind": self.card.kind,
                      "input": self.record.input_name, "outputs": self.record.output_names,
                      **(self.model_info or {})},
            "record": {"samples": int(self.record.n), "step_s": self.record.h,
                       "duration_s": float(self.record.t[-1] - self.record.t[0] + self.record.h),
                       "noise_sigma": [float(s) for s in self.replay.sigma]},
            "settings": {"window_s": self.replay.L * self.record.h, "bic_threshold": THRESHOLD,
                         "relevance_min": RELEVANCE_MIN,
                         "evaluations": ex.n_eval},
        }

    def augmented_card(self) -> ModelCard:
        """The input card with the found effects appended (the best candidate if tied).

        An fmu/python card is written as the ``state_space`` card of its linearisation (with the
        fixed effects the linearisation needed), since that is the model the effects were
        fitted to, and card blocks simulate effects on linear cards only.
        """
        if self.card.kind in ("transfer_function", "state_space"):
            card = self.card.model_copy(deep=True)
        else:
            m = self.replay.model
            card = ModelCard(kind="state_space", name=f"{self.card.name}_linear",
                             description=f"linearisation of {self.card.kind} card "
                                         f"{self.card.name!r}: "
                                         f"{(self.model_info or {}).get('linearized_from', '')}",
                             input=self.card.input, output=self.card.output,
                             A=_clean(m.A), B=_clean(m.B), C=_clean(m.C), D=_clean(m.D),
                             output_order=m.order,
                             effects=[EffectSpec(name=k, parameters={CATALOGUE[k].key: float(v)})
                                      for k, v in self.replay.base.items()])
        best = self.explanation.best
        for q in self.output_steps():
            card.effects = [e for e in card.effects if e.selector != ("output", q["parameters"]["output"])]
            card.effects.append(EffectSpec(name="quantization", parameters=q["parameters"]))
        for name in best.names:
            card.effects = [e for e in card.effects if e.name != name or e.selector]  # re-fitted
            card.effects.append(EffectSpec(name=name,
                                           parameters={CATALOGUE[name].key: float(best.params[name])},
                                           delta_bic=float(best.member_delta_bic.get(name, best.delta_bic))))
        card.source = (f"bench diagnose: {self.verdict} on {self.record.n} samples "
                       f"({self.record.input_name} -> {', '.join(self.record.output_names)})")
        return card


def _clean(M: np.ndarray) -> list:
    """A linearisation's matrix for a card: entries at rounding level (a numerical 1e-25 where
    the model has a structural 0) written as 0, as the card's coefficient range requires."""
    M = np.asarray(M, float)
    tol = max(1e-12, 1e-12 * float(np.max(np.abs(M)))) if M.size else 0.0
    return np.where(np.abs(M) < tol, 0.0, M).tolist()


def _status(c: Candidate) -> str:
    """``valid``, ``at_bound`` (an estimate at its search bound: the effect does not fit),
    ``negligible`` (a member changes < RELEVANCE_MIN of the signal) or ``unsupported`` (a
    member's BIC support is below the threshold)."""
    if c.valid:
        return "valid"
    if c.at_bound:
        return "at_bound"
    if any(v < RELEVANCE_MIN for v in c.relevance.values()):
        return "negligible"
    return "unsupported"


def _summary(name: str, cand: Candidate, ex: Explanation, ci=None, modelled=None) -> str:
    k = CATALOGUE[name]

    def val(v):
        return f"{v * 1e3:.1f} ms" if name == "input_delay" else f"{v:.4g} {k.unit}"

    d = cand.member_delta_bic.get(name, cand.delta_bic)
    s = f"{k.description}: {k.key} = {val(cand.params[name])}"
    if modelled is not None:
        now = cand.params[name]
        s += (f" (the model has {val(modelled)}; this record says "
              f"{f'{now * 1e3:.0f} ms' if name == 'input_delay' else val(now)})")
    if ci:
        s += f" (95 % interval {val(ci[0])} to {val(ci[1])})"
    s += f"; BIC drops by {d:.1f} when it is added"
    if len(cand.names) > 1:
        s += f" (fitted jointly with {', '.join(n for n in cand.names if n != name)})"
    return s


def diagnose(card: ModelCard, signals, *, input_name: str | None = None,
             output_names: list[str] | None = None, window_s: float = 1.0,
             effects: list[str] | None = None) -> Diagnosis:
    """Diagnose ``card`` against a record.

    Parameters
    ----------
    card : ModelCard
        transfer_function or state_space card (its own ``effects`` are kept as part of the
        nominal model and not searched again).
    signals : bench.signals.Signals
        The record.
    input_name, output_names : optional
        Record signals overriding the card's ``input`` / ``output``.
    window_s : float
        Free-response window [s].
    effects : list of str, optional
        Restrict the catalogue.
    """
    if card.kind == "vehicle":
        return diagnose_vehicle(card, signals, window_s=window_s, effects=effects)
    t0 = time.perf_counter()
    c0 = time.process_time()
    info: dict = {}
    fixed: dict[str, float] = {}
    if card.kind in ("transfer_function", "state_space"):
        model = card.linear_model()
    else:  # fmu / python: replayed through the plant's linearisation (plant_cards.py)
        # imported here: it brings bench.fmi and fmpy, which a linear card's diagnosis (the
        # usual one, started from the command line) does not need
        from bench.plants.card_linearize import linearize_card

        model, fixed, info = linearize_card(card)
    outs = output_names or card.outputs
    if len(outs) != model.n_outputs:
        raise ConfigError(f"model card {card.name!r} has {model.n_outputs} output(s), "
                          f"got {len(outs)} record signal(s): {', '.join(outs)}")
    rec = prepare_record(signals, input_name or card.input, list(outs))
    base = {**fixed, **card.effect_values}
    # effects the card or case already models are searched again from their value (a
    # case's 60 ms against a record's 90 ms is a moved delay, not an extra lag)
    names = list(effects or CATALOGUE)
    if effects:
        for n in effects:
            if n not in CATALOGUE:
                raise ConfigError(f"unknown effect {n!r}{nearest(n, CATALOGUE)}; "
                                  f"known: {', '.join(CATALOGUE)}")
    # an output rounded by its device (a BNO055's Euler steps) shows in the record's own values;
    # one the card states is part of its model (noise), not a finding
    known = card.output_steps
    known_steps = [known.get(o) for o in card.outputs]
    found_steps = [None if k else lattice(y) for k, y in zip(known_steps, rec.Y)]
    steps = [k or f for k, f in zip(known_steps, found_steps)]
    r = Replay(model, rec, window_s=window_s, base=base, steps=steps)
    ex = explain(r, names=names)
    res0 = r.residual_series({})
    yhat0 = r.prediction({})
    res1 = r.residual_series(ex.best.params) if ex.best.names else res0
    tt = rec.t[:r.n_used]
    uu = rec.u[:r.n_used]
    structure = _structure(r, res1, ex.best.params)
    # fit per output: windowed (each window its free response) and free run (one state per
    # FREE_RUN_S segment): where a user looks, a wrong gain shows
    Yu = rec.Y[:, :r.n_used]
    run0 = r.free_run({}, FREE_RUN_S)
    run1 = r.free_run(ex.best.params, FREE_RUN_S) if ex.best.names else run0
    fit = {"segment_s": FREE_RUN_S, "outputs": {
        name: {"windowed_before": _fit_percent(Yu[i], Yu[i] - res0[i]),
               "windowed_after": _fit_percent(Yu[i], Yu[i] - res1[i]),
               "free_run_before": _fit_percent(Yu[i], run0[i]),
               "free_run_after": _fit_percent(Yu[i], run1[i])}
        for i, name in enumerate(rec.output_names)}}
    wins: list[dict] = []
    bands: list[dict] = []
    for i, name in enumerate(rec.output_names):
        wins += locate.windows(tt, res0[i], noise_sigma(rec.Y[i]), uu, name, h=rec.h)
        for b in locate.bands(uu, res0[i], yhat0[i], h=rec.h):
            b["signal"] = name
            bands.append(b)
    coords = coordinates(r)
    intervals = {name: profile_interval(r, ex.best.params, ex.best.sse, name, coords,
                                        n_eff=ex.n_eff or None)
                 for name in ex.best.names}
    checks0 = locate.residual_checks(res0[0], uu)
    checks1 = locate.residual_checks(res1[0], uu)
    # NRMSE on held-out blocks: each fold scored with parameters fitted on the other fold
    # ||y - mean(y)|| per output over the used samples, weighted like the residual
    Yu = rec.Y[:, :r.n_used]
    denom = float(np.sum(((Yu - Yu.mean(axis=1, keepdims=True)) * r.w[:, None]) ** 2))
    nr0 = float(np.sqrt(ex.heldout["sse_before"] / denom))
    nr1 = float(np.sqrt(ex.heldout["sse_after"] / denom))
    return Diagnosis(card, rec, r, ex, wins, bands, checks0, checks1, nr0, nr1,
                     time.perf_counter() - t0, time.process_time() - c0, info, intervals,
                     steps=found_steps, structure=structure, fit=fit,
                     free_runs=(run0, run1))


def _structure(r: Replay, res: np.ndarray, params: dict) -> dict:
    """:func:`bench.diagnose.structure.residual_structure` on a single-axis record: the input
    two samples earlier, the predicted output, its rate, square and time."""
    rec = r.rec
    n = r.n_used
    pred = rec.Y[:, :n] - res
    u = rec.u[:n]
    sig = {f"{rec.input_name} (input)": np.concatenate([np.full(2, u[0]), u[:-2]]),
           "time": rec.t[:n] - rec.t[0]}
    for i, o in enumerate(rec.output_names):
        sig[f"{o} (predicted)"] = pred[i]
        sig[f"|{o}| {o} (predicted)"] = np.abs(pred[i]) * pred[i]
        sig[f"{o} rate (predicted)"] = np.gradient(pred[i], rec.h)
    return residual_structure(res, sig, L=r.L, names=rec.output_names, t=rec.t[:n],
                              floors=r.sigma, u=u, h=rec.h, y=rec.Y[:, :n])


def _fit_percent(y: np.ndarray, yhat: np.ndarray) -> float | None:
    """MATLAB compare's fit % (100 (1 - NRMSE)) over the finite samples, floored at -999."""
    ok = np.isfinite(yhat)
    if ok.sum() < 10:
        return None
    d = float(np.linalg.norm(y[ok] - y[ok].mean()))
    if d == 0:
        return None
    return round(max(100.0 * (1.0 - float(np.linalg.norm(y[ok] - yhat[ok])) / d), -999.0), 2)


def leftover_misfit(doc: dict) -> str:
    """A warning when the chosen model's residual is still not white (empty when it is; a
    vehicle diagnosis says ``unexplained`` instead)."""
    if doc["model"].get("kind") == "vehicle":
        return ""
    after = doc["residual_checks"]["after"]
    if after["white"]:
        return ""
    rounded = [e["parameters"]["output"] for e in doc["effects"]
               if e["name"] == "quantization" and "output" in e["parameters"]]
    if rounded and not doc.get("unexplained"):
        return (f"the residual is not white ({after['autocorr_outside']} of {after['lags']} "
                f"autocorrelation lags outside the 99 % band): it carries the rounding of "
                f"{', '.join(rounded)} (the output quantisation above), not a missing effect -- "
                f"nothing else in it follows the input or the response")
    return (f"the residual {'after the found effects' if doc['effects'] else 'of the model'} is "
            f"not white ({after['autocorr_outside']} of {after['lags']} autocorrelation lags "
            f"outside the 99 % band, largest {after['autocorr_max']:.2f}): a misfit remains "
            f"that no catalogue effect explains")
