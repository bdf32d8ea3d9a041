"""One whole-vehicle diagnosis: replay, explain, check what is left, and the result it prints.

Usage::

    d = diagnose_vehicle(card, signals)          # card: kind: vehicle
    d.to_json()                                  # the stable output (the single-axis schema, extended)
    d.corrected_card()                           # the vehicle with the found effects (-o)

What is left (honesty): after the best set the residual of every output is tested
for structure a missing effect would leave -- correlation with what the vehicle did (the
commands, the motor commands, the predicted attitude, rates and height and their products
and squares, time), each correlation on its effective sample size (Bartlett: the residual's
and the signal's lag-1 autocorrelations).  The largest |z| over outputs and signals above
``UNEXPLAINED_Z`` (ours, calibrated on clean records, see the README) makes the verdict
``unexplained``: the record shows physics the catalogue cannot express.  It names the output,
the signal, the axis and the time windows where the residual stands out.  A best set whose
parameters the record wants different in different parts of the flight (``consistency``, see
:func:`bench.diagnose.vehicle_select.drift`) is ``unexplained`` too, with each parameter's range.
So is a set that leaves a significant structure as large as the sensor's noise
(:func:`incomplete_story`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from bench.diagnose import locate
from bench.diagnose.select import RELEVANCE_MIN, THRESHOLD, TIE
from bench.diagnose.structure import UNEXPLAINED_Z, residual_structure
from bench.diagnose.vehicle_catalogue import Entry
from bench.diagnose.vehicle_replay import VehicleReplay, prepare_vehicle_record
from bench.diagnose.vehicle_select import (
    CONSISTENCY_RATIO,
    DRIFT_SEGMENTS,
    SHARE_MIN,
    SHORT_WINDOW_S,
    VCandidate,
    VehicleExplanation,
    explain_vehicle,
)
from bench.plants import vehicle_model as vm
from bench.plants.cards import EffectSpec, ModelCard
from bench.plants.effects import VEHICLE_CATALOGUE

#: free-run segment [s] (ours): long enough that a wrong vehicle drifts visibly
FREE_RUN_S = 10.0
#: a found set is incomplete when a significant structure it leaves on an output has an rms of
#: at least this share of the output's noise floor (ours; see :func:`incomplete_story`)
STORY_AMPLITUDE = 0.5

_AXIS_OF = {"phi": "roll", "p": "roll", "acc_y": "roll", "theta": "pitch", "q": "pitch",
            "acc_x": "pitch", "psi": "yaw", "r": "yaw", "height": "collective",
            "acc_z": "collective"}


@dataclass
class VehicleDiagnosis:
    """Result of :func:`diagnose_vehicle` (see :meth:`to_json`)."""

    card: ModelCard
    replay: VehicleReplay
    explanation: VehicleExplanation
    windows: list
    fit: dict
    structure: dict
    nrmse_before: float
    nrmse_after: float
    runtime_s: float
    cpu_s: float
    #: known quantities re-fitted within their stated accuracy (see :func:`refine_nominal`)
    refined: dict = field(default_factory=dict)
    #: predictions for the report: {"windowed": (before, after), "free_run": (before, after)},
    #: each (p, n_used)
    predictions: dict = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        if self.structure.get("unexplained"):
            return "unexplained"
        if self.explanation.verdict == "no_missing_physics" and self.output_steps():
            return "mismatch"  # the only finding: a device rounds an output the card says not
        return self.explanation.verdict

    def output_steps(self) -> list[dict]:
        """Output quantisation the record shows (its values lie on a lattice) where the card
        states none or another step (model-free; the rounding error is counted as noise)."""
        out = []
        for o in self.replay.names:
            q = self.replay.detected.get(o, {}).get("quantization")
            known = self.card.sensors.get(o)
            stated = known.quantization if known is not None else None
            if not q or (stated and abs(q - stated) <= 0.1 * stated):
                continue
            ev = {"summary": f"output {o} takes values on multiples of {q:.6g} only"
                             + (f" (the card states {stated:.6g})" if stated else "")
                             + ": the device rounds it (its rounding error is counted as noise)",
                  "ci95": None, "equivalent": [], "jointly_fitted_with": [],
                  "label": f"quantization[output={o}]"}
            if stated:
                ev["modelled"] = stated
            out.append({"name": "quantization", "parameters": {"output": o, "step": json_round(q, 12)},
                        "delta_bic": None, "evidence": ev})
        return out

    # -- reporting ----------------------------------------------------------------------------
    def effect_dicts(self, c: VCandidate) -> list[dict]:
        ex = self.explanation
        out = []
        base = self.replay.base
        for e, z in zip(c.entries, c.z):
            if e.nuisance:
                continue
            params = e.reported(z)
            params = {k: (json_round(v, 9) if isinstance(v, float) else v) for k, v in params.items()}
            modelled = _modelled(e, base, self.replay.vehicle)
            summary = _summary(e, params, modelled, c.member_delta_bic.get(e.label, c.delta_bic))
            ev = {"summary": summary,
                  "ci95": None,
                  "heldout_gain_chi2": json_round(ex.heldout.get("gain_chi2", {}).get(e.label))
                  if c is ex.best else None,
                  "equivalent": ex.equivalent.get(e.label, []) if c is ex.best else [],
                  "jointly_fitted_with": [x.label for x in c.entries if x is not e],
                  "label": e.label}
            if modelled is not None:
                ev["modelled"] = modelled
            if e.hidden:
                ev["fitted_with"] = {k: json_round(v, 6) for k, v in e.values(z).items()
                                     if k in e.hidden}
            if e.label in ex.trends and c is ex.best:
                ev["trend"] = ex.trends[e.label]
            out.append({"name": e.name, "parameters": params,
                        "delta_bic": json_round(c.member_delta_bic.get(e.label, c.delta_bic)),
                        "evidence": ev})
        return out

    def to_json(self) -> dict:
        ex = self.explanation
        r = self.replay
        best = ex.best
        alts = [{"effects": self.effect_dicts(a), "delta_bic": json_round(a.delta_bic),
                 "bic_gap": json_round(a.bic - best.bic)} for a in ex.alternatives]
        table = sorted(ex.candidates, key=lambda c: c.bic)
        detected = {o: {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
                    for o, d in r.detected.items() if d}
        return {
            **headline(self, (self.effect_dicts(best) if best.effects else []) + self.output_steps(),
                       alts),
            "windows": self.windows,
            "bands": [],
            "candidates": [{"effects": list(c.labels),
                            "parameters": {e.label: e.values(z) for e, z in zip(c.entries, c.z)
                                           if not e.nuisance},
                            "delta_bic": json_round(c.delta_bic), "valid": c.valid,
                            "status": c.status,
                            "relevance": {k: json_round(v, 6) for k, v in c.relevance.items()}}
                           for c in table[:40]],
            "residual_checks": {"after": {"white": not self.structure.get("unexplained")}},
            "dropped_on_heldout": ex.dropped,
            "consistency": ex.consistency,
            "negligible": {k: json_round(v, 6) for k, v in ex.negligible.items()},
            "model": {"name": self.card.name, "kind": "vehicle", "rig": r.rig,
                      "inputs": self.card.inputs, "outputs": r.names,
                      "vehicle": self.card.vehicle or "paper", "nominal_refined": self.refined},
            "record": {"samples": int(r.rec.n), "step_s": r.h,
                       "duration_s": float(r.rec.t[-1] - r.rec.t[0] + r.h),
                       "noise_sigma": [float(x) for x in r.floor],
                       "detected": detected},
            "settings": {"window_s": r.L * r.h, "short_window_s": SHORT_WINDOW_S,
                         "bic_threshold": THRESHOLD, "tie": TIE, "relevance_min": RELEVANCE_MIN,
                         "share_min": SHARE_MIN, "consistency_segments": DRIFT_SEGMENTS,
                         "consistency_ratio": CONSISTENCY_RATIO,
                         "unexplained_z": UNEXPLAINED_Z, "story_amplitude": STORY_AMPLITUDE,
                         "free_run_segment_s": FREE_RUN_S,
                         "evaluations": ex.n_eval},
        }

    def augmented_card(self) -> ModelCard:
        """``-o``: the corrected vehicle (:meth:`corrected_card`)."""
        return self.corrected_card()

    def corrected_card(self) -> ModelCard:
        """The input card with the found effects (re-fitted ones replaced): a vehicle card
        ``bench run`` can fly (``plant: {card: ...}``).  Delays go into the vehicle overrides
        (``delay_s``), which a case's command path takes from its plant's vehicle."""
        card = self.card.model_copy(deep=True)
        best = self.explanation.best
        overrides = {k: (dict(v) if isinstance(v, dict) else v) for k, v in card.overrides.items()}
        effects = list(card.effects)
        sensors = {k: v.model_copy() for k, v in card.sensors.items()}
        for e, z in zip(best.entries, best.z):
            params = {k: v for k, v in e.values(z).items() if k not in e.of_record}
            if e.nuisance and e.name == "sensor_lag":  # the stated lag as the record has it
                sensors[e.selector[1]].cutoff_rad_s = float(params["cutoff_rad_s"])
                continue
            if e.nuisance:
                continue
            if e.name == "input_delay":
                key = vm.DELAY_KEYS[params["axis"]]
                overrides.setdefault("delay_s", {})[key] = float(params["delay_s"])
                continue
            effects = [x for x in effects if not (x.name == e.name and x.selector == e.selector)]
            effects.append(EffectSpec(name=e.name, parameters=params,
                                      delta_bic=float(best.member_delta_bic.get(e.label, 0.0))))
        for q in self.output_steps():  # the record's own sensor steps
            o = q["parameters"]["output"]
            effects = [x for x in effects if not (x.name == "quantization"
                                                  and x.selector == ("output", o))]
            effects.append(EffectSpec(name="quantization", parameters=dict(q["parameters"])))
        card.effects = effects
        card.overrides = overrides
        card.sensors = sensors
        card.source = (f"bench diagnose: {self.verdict} on {self.replay.rec.n} samples "
                       f"({', '.join(self.replay.names)})")
        return card


def _modelled(e, base: vm.Effects, vehicle):
    """The card's value of a re-fitted entry (delays, and effects the card already had)."""
    if e.name == "sensor_lag":  # a lag the card already has as an effect (after a stated one)
        lag = base.sensors.get(e.selector[1], {}).get("extra_lag")
        return float(lag) if lag else None
    if e.name == "input_delay":
        return float(base.delays(vehicle)[vm.AXES.index(e.selector[1])])
    if e.name == "motor_lag":
        return float(base.cutoffs(vehicle)[e.selector[1] - 1])
    if e.name == "motor_efficiency" and base.efficiency[e.selector[1] - 1] != 1.0:
        return float(base.efficiency[e.selector[1] - 1])
    return None


def _summary(e, params: dict, modelled, dbic) -> str:
    nums = {k: v for k, v in params.items() if k not in ("axis", "output", "motor")}
    where = f" ({e.selector[0]} {e.selector[1]})" if e.selector else ""
    desc = VEHICLE_CATALOGUE[e.name].description if e.name in VEHICLE_CATALOGUE else e.name
    if e.name == "input_delay":
        s = f"transport delay{where}: {1e3 * nums['delay_s']:.1f} ms"
        if modelled is not None:
            s += f" (the card models {1e3 * modelled:.0f} ms; this record says " \
                 f"{1e3 * nums['delay_s']:.0f} ms)"
    else:
        vals = ", ".join(f"{k} = {v:.4g}" for k, v in nums.items())
        s = f"{desc}{where}: {vals}"
        if modelled is not None:
            s += f" (the card models {modelled:.4g})"
    return s + f"; BIC drops by {dbic:.1f} when it is added"


def headline(d, effects: list, alternatives: list) -> dict:
    """The fields a diagnosis document starts with, single-axis or vehicle (``d`` has
    ``verdict``, ``nrmse_before/after``, ``runtime_s``, ``cpu_s``, ``fit`` and ``structure``;
    schema: docs/schemas/diagnose_output.schema.json)."""
    return {
        "verdict": d.verdict,
        "effects": effects,
        "alternatives": alternatives,
        "nrmse_before": json_round(d.nrmse_before, 6),
        "nrmse_after": json_round(d.nrmse_after, 6),
        "fit_percent_before": json_round(100.0 * (1.0 - d.nrmse_before), 3),
        "fit_percent_after": json_round(100.0 * (1.0 - d.nrmse_after), 3),
        "fit": d.fit,
        "runtime_s": json_round(d.runtime_s, 3),
        "cpu_s": json_round(d.cpu_s, 3),
        "unexplained": d.structure if d.structure and d.structure.get("unexplained") else None,
        "residual_structure": d.structure,
    }


def json_round(v, nd: int = 3):
    """``v`` rounded to ``nd`` decimals for the JSON document; None when absent or not finite."""
    if v is None:
        return None
    v = float(v)
    if not np.isfinite(v):
        return None
    return round(v, nd)


# -- what is left -------------------------------------------------------------------------------
def incomplete_story(structure: dict, threshold: float = STORY_AMPLITUDE) -> dict | None:
    """The output on which a found set leaves structure as large as the sensor's noise, or None.

    ``structure`` is :func:`vehicle_structure`'s result for the best set.  An output qualifies
    when its residual's strongest correlation is significant (``z`` > ``UNEXPLAINED_Z``) and the
    structured part's rms per sample is at least ``threshold`` times the output's noise floor
    (``amplitude``); the loudest one is returned (its per-output entry and name).

    Decisions (ours): the share floor (``RELEVANCE_MIN`` of the output's variation) keeps a
    nominal model's sub-percent imperfection on a clean, high-SNR record from being called
    physics -- right when nothing is claimed.  A claimed set is a stronger statement: that what
    is left is noise.  Several catalogue entries can together imitate one physical cause the
    catalogue lacks (a bent motor mount: a yaw bias, a yaw gain and a motor a hair stronger) and
    leave only a few tenths of a percent of the output -- but a structure as large as the noise
    itself, there in every window.  ``STORY_AMPLITUDE`` = 0.5: on the development twins the
    right sets left at most 0.22 of the floor; such imitations left about 1.
    """
    loud = {o: v for o, v in (structure.get("per_output") or {}).items()
            if v["z"] > UNEXPLAINED_Z and v.get("amplitude", 0.0) >= threshold}
    if not loud:
        return None
    o = max(loud, key=lambda k: loud[k]["amplitude"])
    return {"output": o, **loud[o]}


def vehicle_structure(r: VehicleReplay, R: np.ndarray) -> dict:
    """:func:`bench.diagnose.structure.residual_structure` with the flight's signals."""
    res = r.series(R)  # (p, n_used)
    pred = r.rec.Y[:, r.used] - res
    sl = r.used
    lag = slice(sl.start - 2, sl.stop - 2)  # commands two samples earlier (feedback)
    U = r.rec.U[:, lag]
    M = vm.MIX @ U
    sig: dict[str, np.ndarray] = {}
    for i in range(4):
        sig[vm.COMMAND_PORTS[i]] = U[i]
        sig[f"m{i + 1}_cmd"] = M[i]
    P = {o: pred[i] for i, o in enumerate(r.names)}
    for o, v in P.items():
        sig[f"{o} (predicted)"] = v
        sig[f"|{o}| {o} (predicted)"] = np.abs(v) * v
    for a, b in (("p", "q"), ("q", "r"), ("p", "r")):
        if a in P and b in P:
            sig[f"{a} {b} (predicted)"] = P[a] * P[b]
    sig["time"] = r.rec.t[sl] - r.rec.t[sl][0]
    for name, v in r.rec.others.items():
        sig[name] = v[sl]
    return residual_structure(res, sig, L=r.L, names=r.names, t=r.rec.t[sl], floors=r.floor,
                              u=r.rec.U[0, sl], h=r.h, axis_of=_AXIS_OF,
                              y=r.rec.Y[:, sl])


def _fit_percent(y: np.ndarray, yhat: np.ndarray) -> float | None:
    ok = np.isfinite(yhat)
    if ok.sum() < 10:
        return None
    d = np.linalg.norm(y[ok] - y[ok].mean())
    if d == 0:
        return None
    return round(float(max(100.0 * (1.0 - np.linalg.norm(y[ok] - yhat[ok]) / d), -999.0)), 2)


def nominal_nuisance(r: VehicleReplay) -> tuple:
    """What the card leaves open, re-fitted with every set of effects as part of the nominal
    model (never reported as an effect; ``model.nominal_refined`` in the JSON): the latency of
    the fused outputs (those the card says are held at their own update rate) in the log, 0 to
    one log sample.  When a fused value is stamped relative to the log's samples a sidecar does
    not say: a value stamped at its update instant and one stamped when the log reads it differ
    by up to a sample (on the vehicle truth's clean twins the fit settles near half a sample at
    100, 200 and 500 Hz alike).  A real sensor lag (tens of ms) is far outside that band and is
    found by the ordinary ``sensor_lag`` entry; the stated fusion lag itself is kept."""
    out = []
    fused = tuple(o for o, s in r.card.sensors.items() if s.rate_hz and o in r.names)
    if fused:
        out.append(Entry("sensor_timing", ("output", fused), ("delay_s",), (0.0,), (r.h,),
                         ((True, True),), (0.0,), (0.2 * r.h,), nuisance=True))
    return tuple(out)


def diagnose_vehicle(card: ModelCard, signals, *, window_s: float = 1.0,
                     effects: list[str] | None = None) -> VehicleDiagnosis:
    """Diagnose a vehicle card against a whole-vehicle record.

    Parameters
    ----------
    card : ModelCard
        ``kind: vehicle`` (vehicle file, rig, known sensors, effects already modelled).
    signals : bench.signals.Signals
    window_s : float
        Window of the final fit [s] (the search starts on :data:`SHORT_WINDOW_S`).
    effects : list of str, optional
        Restrict the catalogue (names).
    """
    t0 = time.perf_counter()
    c0 = time.process_time()
    rec = prepare_vehicle_record(signals, card)
    r = VehicleReplay(card, rec, window_s=window_s)
    nuisance = nominal_nuisance(r)
    short = None
    if window_s > SHORT_WINDOW_S:
        short = VehicleReplay(card, rec, window_s=SHORT_WINDOW_S)
    ex = explain_vehicle(r, short=short, names=effects, nuisance=nuisance)
    refined = {}
    for e, z in zip(ex.best.entries, ex.best.z):
        if e.nuisance and e.name == "sensor_lag":
            refined[e.selector[1]] = {"stated_cutoff_rad_s": float(card.sensors[e.selector[1]].cutoff_rad_s),
                                      "cutoff_rad_s": round(float(1.0 / z[0]), 3)}
        elif e.nuisance:
            refined["fused_output_latency_s"] = round(float(z[0]), 6)
    best = ex.best
    fx_best = best.fx(r.base)
    fx_nom = ex.nominal.fx(r.base)
    R0, R1 = r.residuals([fx_nom, fx_best])
    structure = vehicle_structure(r, R1)
    loud = incomplete_story(structure) if best.effects else None
    if loud and not structure.get("unexplained"):
        # the set is not the whole story: point at what it leaves (not at the top z)
        top = structure.get("output")
        structure = {**structure, **loud, "unexplained": True, "story_incomplete": True}
        if loud["output"] != top:
            i = r.names.index(loud["output"])
            wins = locate.windows(rec.t[r.used], r.series(R1)[i], float(r.floor[i]),
                                  rec.U[0, r.used], loud["output"], h=r.h)
            structure["windows"] = [{"t0": w["t0"], "t1": w["t1"]} for w in wins[:10]]
    if ex.consistency.get("inconsistent"):
        # the record wants other values of the set's parameters in other parts of the flight:
        # no constant entry of the catalogue is the physics (see vehicle_select.drift)
        structure = {**structure, "unexplained": True,
                     "residual_structured": bool(structure.get("unexplained")),
                     "parameters_change": ex.consistency["changes"]}
    # fit per output: windowed (each 1 s window its own state) and free run (one per segment)
    y = rec.Y[:, r.used]
    win0 = y - r.series(R0)
    win1 = y - r.series(R1)
    free0 = r.free_run(fx_nom, FREE_RUN_S)
    free1 = r.free_run(fx_best, FREE_RUN_S) if best.effects else free0
    fit = {"segment_s": FREE_RUN_S, "outputs": {}}
    for i, o in enumerate(r.names):
        fit["outputs"][o] = {
            "windowed_before": _fit_percent(y[i], win0[i]),
            "windowed_after": _fit_percent(y[i], win1[i]),
            "free_run_before": _fit_percent(y[i], free0[i]),
            "free_run_after": _fit_percent(y[i], free1[i]),
        }
    wins = []
    res0 = r.series(R0)
    for i, o in enumerate(r.names):
        wins += locate.windows(rec.t[r.used], res0[i], float(r.floor[i]), rec.U[0, r.used], o,
                               h=r.h)
    # held-out NRMSE, outputs weighted by their noise floor (dimensionless)
    yw = (y - y.mean(axis=1, keepdims=True)) / r.sigma[:, None]
    denom = float(np.sum(yw * yw))
    ho = ex.heldout
    nr0 = float(np.sqrt(np.sum(ho["sse_before"] / r.sigma ** 2) / denom))
    nr1 = float(np.sqrt(np.sum(ho["sse_after"] / r.sigma ** 2) / denom))
    d = VehicleDiagnosis(card, r, ex, wins, fit, structure, nr0, nr1, 0.0, 0.0,
                         predictions={"windowed": (win0, win1), "free_run": (free0, free1)},
                         refined=refined)
    d.runtime_s = time.perf_counter() - t0
    d.cpu_s = time.process_time() - c0
    return d
