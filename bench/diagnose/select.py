"""Select the missing physics: BIC over singles and pairs, held-out confirmation, ties.

* Every catalogue effect is fitted alone (this *is* the cheap screen); the best few
  (``TOP_K``, ours) with positive support are then fitted in all pairs, jointly, and the best
  single is paired with every other effect (a forward step: an effect that explains nothing
  on its own while another dominates would never pass the screen).
* ``BIC = N ln(SSE/N) + k ln N`` with k the effect parameters (the windows' free initial
  states are the same for every candidate, see :mod:`bench.diagnose.replay`).  BIC rather than
  AIC: AIC over-selects on long records.  An effect set is *valid* when removing any one of its
  effects costs more than ``THRESHOLD`` (ours: 10, "very strong" on the Kass-Raftery scale --
  it is also what keeps clean records clean with a dozen candidates tried).
* The best valid set is confirmed on held-out contiguous blocks: windows alternate between two
  folds, each fold's parameters are refitted on the other and scored on it (a short burst
  still lands in both folds); an effect whose held-out improvement is below ``HELDOUT_MIN``
  (in units of the noise variance) is dropped.
* BIC assumes white residuals: when the best candidate's residual still has a lag-1
  autocorrelation above ``RHO_MIN`` (a misfit the catalogue cannot express), all candidates are
  rescored with the AR(1) effective sample size N (1 - rho) / (1 + rho), so small extra effects
  do not get "significant" by soaking up that misfit.
* Relevance floor: statistical support alone is not enough on a record whose signal is
  hundreds of times the noise -- there any model imperfection at the 0.3 % level is
  "significant" (a 0.35 % gain error found next to an 8 rad/s lag, mimicking a half-step
  timing difference of the actuator).  An effect is *negligible* when, in every window, it
  changes the prediction by less than ``RELEVANCE_MIN`` of the window's own signal variation;
  such an effect is within the accuracy the nominal model's parameters are known to, not
  missing physics, and a set containing one is not valid.  Every set is then ranked by its
  BIC *refined* by its best negligible extension, and each member must beat the refined rest
  of its set, so an effect cannot win by fitting what a sub-percent refinement fits better.
* Other valid sets within ``TIE`` of the best refined BIC are *alternatives*: the verdict is then
  ``indistinguishable`` (e.g. a 60 ms delay vs a 15 rad/s lag when nothing excites above
  ~10 rad/s).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from bench.diagnose.fit import Fit, coordinates, fit_one, fit_set
from bench.diagnose.replay import Replay
from bench.plants import lti
from bench.plants.effects import CATALOGUE

THRESHOLD = 10.0
TIE = 10.0
TOP_K = 5
HELDOUT_MIN = 2.0
RHO_MIN = 0.1  # residual lag-1 correlation above which BIC uses the effective sample size (ours)
#: smallest per-window change of the prediction, relative to the window's signal variation, for
#: an effect to count as missing physics (ours: 1 %, about the accuracy a nominal model's own
#: parameters are identified to -- bench identify recovers I_xx to 1 %, b_T to 0.5 %)
RELEVANCE_MIN = 0.01

#: in single-input output-error replay of a linear model, an actuator lag and a sensor lag of
#: the same cutoff have the same transfer function (they commute): only the noise path differs.
#: sensor_lag is therefore not fitted separately; it is reported as the equivalent explanation.
EQUIVALENT = {"actuator_lag": ["sensor_lag"]}


@dataclass
class Candidate:
    """One fitted effect set."""

    names: tuple[str, ...]
    params: dict[str, float]
    sse: float
    bic: float
    delta_bic: float  # vs the nominal model
    member_delta_bic: dict[str, float] = field(default_factory=dict)
    valid: bool = False
    #: member -> largest per-window relative change of the prediction (see :func:`relevance`)
    relevance: dict[str, float] = field(default_factory=dict)
    #: BIC of the set refined within the nominal model's accuracy (ranking score, see _score)
    score: float = 0.0
    #: members whose estimate sits at a search bound: the effect does not fit
    at_bound: list = field(default_factory=list)


@dataclass
class Explanation:
    """The outcome of :func:`explain`."""

    verdict: str
    best: Candidate
    nominal: Candidate
    alternatives: list[Candidate]
    candidates: list[Candidate]
    heldout: dict  # sse/nrmse before and after on held-out blocks, per-effect held-out gains
    dropped: list[str]
    n_eval: int
    #: effects of otherwise supported sets that were set aside as negligible: name -> relevance
    negligible: dict = field(default_factory=dict)
    rho: float = 0.0  # lag-1 autocorrelation of the best candidate's residual
    n_eff: float = 0.0  # sample size BIC used (N, or the AR(1) effective size when rho > RHO_MIN)


def bic(sse: float, n: float, k: int) -> float:
    """``n ln(sse / n) + k ln n`` (Gaussian residuals, ``k`` effect parameters)."""
    return float(n * np.log(max(sse, 1e-300) / n) + k * np.log(n))


def catalogue_for(r: Replay, names=None) -> list[str]:
    """Effects that apply to this model (plant-side ones need an angle/rate output)."""
    names = list(names or CATALOGUE)
    out = []
    for n in names:
        if n == "sensor_lag" and "actuator_lag" in names:
            continue
        if CATALOGUE[n].stage == "plant" and (r.model.order < 1 or r.model.n_outputs != 1):
            continue
        if n == "pole_error" and lti.nominal_pole(r.model) is None:
            continue
        out.append(n)
    return out


def explain(r: Replay, *, names=None, top_k: int = TOP_K) -> Explanation:
    """Fit the catalogue on ``r`` and decide.

    Parameters
    ----------
    r : Replay
    names : list of str, optional
        Restrict the catalogue (default: all that apply).
    top_k : int
        Singles carried into the pair fits.
    """
    N = r.n_samples
    coords = coordinates(r)
    sse0 = r.sse({})
    nominal = Candidate((), {}, sse0, bic(sse0, N, 0), 0.0, {}, True)
    n_eval = 1
    singles: dict[str, Candidate] = {}
    for name in catalogue_for(r, names):
        f = fit_one(r, name, coords)
        n_eval += f.n_eval
        b = bic(f.sse, N, 1)
        d = nominal.bic - b
        singles[name] = Candidate((name,), f.params, f.sse, b, d, {name: d})
    ranked = sorted(singles.values(), key=lambda c: c.bic)
    screened = [c for c in ranked if c.delta_bic > 0][:top_k]
    combos = list(itertools.combinations(screened, 2))
    if ranked and ranked[0].delta_bic > THRESHOLD:
        # forward step from the best single over the whole catalogue: a second effect that does
        # nothing alone (a 30 ms delay under a damping error) never makes the screen
        lead = ranked[0]
        seen = {frozenset(c.names[0] for c in pair) for pair in combos}
        for other in ranked[1:]:
            if frozenset((lead.names[0], other.names[0])) not in seen:
                combos.append((lead, other))
    pairs: list[Candidate] = []
    for a, b_ in combos:
        names2 = tuple(sorted((a.names[0], b_.names[0]), key=list(CATALOGUE).index))
        start = {a.names[0]: a.params[a.names[0]], b_.names[0]: b_.params[b_.names[0]]}
        f = fit_set(r, names2, coords, start=start)
        n_eval += f.n_eval
        pairs.append(Candidate(names2, f.params, f.sse, 0.0, 0.0))
    cands = [nominal] + ranked + pairs
    negligible: dict[str, float] = {}
    valid = _prefer_physics(_score(r, cands, nominal, N, negligible, coords))
    best = valid[0]
    # misspecification guard: BIC assumes white residuals.  When even the best candidate leaves
    # a correlated residual (a systematic misfit the catalogue cannot express), every further
    # effect "explains" part of it; score with the AR(1) effective sample size instead.
    rho = lag1(r, best)
    n_eff = N
    if rho > RHO_MIN:
        n_eff = N * (1.0 - rho) / (1.0 + rho)
        negligible = {}
        valid = _prefer_physics(_score(r, cands, nominal, n_eff, negligible, coords))
        best = valid[0]
    dropped: list[str] = []
    heldout, best, more, d = _confirm(r, best, singles, nominal, coords, n_eff / N)
    n_eval += more
    dropped += d
    if best.names:
        # neither a part of the best set nor the best set plus effects the held-out check
        # rejected is an alternative explanation
        alternatives = [c for c in valid if c is not best and c.names and c.score - best.score < TIE
                        and not set(c.names) < set(best.names)
                        and not set(c.names) > set(best.names)]
    else:
        alternatives = []
    if not best.names:
        verdict = "no_missing_physics"
    elif alternatives:
        verdict = "indistinguishable"
    else:
        verdict = "mismatch"
    return Explanation(verdict, best, nominal, alternatives, cands, heldout, dropped, n_eval,
                       negligible, rho, n_eff)


def relevance(r: Replay, cand: Candidate, name: str, rest: dict[str, float] | None = None) -> float:
    """How much member ``name`` of ``cand`` changes the prediction.

    The largest, over windows, of ``||yhat(cand) - yhat(rest)|| / ||y - mean(y)||`` within the
    window (a burst effect counts where it acts; each window keeps its own free response, so
    the ratio is of what the effect itself changes).  ``rest`` is the set without ``name``,
    *re-fitted* when given: a pair that merely re-parametrises one effect (an 8 rad/s lag as
    a motor pole moved to 8 plus a lag at the old 15.36) changes little against the re-fitted
    single, though much against the pair's own other member alone.
    """
    if rest is None:
        rest = {k: v for k, v in cand.params.items() if k != name}
    d = r.prediction(cand.params) - r.prediction(rest)
    y = r.rec.Y[:, :r.n_used]
    L = r.L
    dw = d.reshape(d.shape[0], r.nw, L)
    yw = y.reshape(y.shape[0], r.nw, L)
    num = np.sqrt(np.sum(dw * dw, axis=(0, 2)))
    den = np.sqrt(np.sum((yw - yw.mean(axis=2, keepdims=True)) ** 2, axis=(0, 2)))
    return float(np.max(num / np.maximum(den, 1e-300)))


def lag1(r: Replay, cand: Candidate) -> float:
    """Lag-1 autocorrelation of a candidate's residual (within windows)."""
    R = r.residual(cand.params)
    return float(np.sum(R[:, 1:] * R[:, :-1]) / max(np.sum(R * R), 1e-300))


def _score(r: Replay, cands: list[Candidate], nominal: Candidate, n: float,
           negligible: dict[str, float], coords=None) -> list[Candidate]:
    """BIC with ``n`` samples, support and validity of every candidate; the valid ones by BIC.

    A member's support (``member_delta_bic``, the issue's ``delta_bic``) is BIC(set without
    it) - BIC(set).  Validity and ranking ask more: every set is scored *refined within the
    nominal model's accuracy* (``score``: the best BIC of the set itself or the set extended by
    an effect that is negligible, :func:`relevance`), and each member must beat the refined rest
    of its set.  Otherwise an effect can pass only because it soaks up a tiny imperfection that
    a sub-percent gain or damping change fits better, and a two-effect set can out-rank the
    true single effect by fitting that imperfection too.
    Members found negligible in an otherwise supported set are recorded in ``negligible``.
    """
    by_names = {c.names: c for c in cands}
    for c in cands:
        c.bic = bic(c.sse, n, len(c.names))
    for c in cands:
        c.delta_bic = nominal.bic - c.bic
        c.member_delta_bic = {m: by_names[tuple(x for x in c.names if x != m)].bic - c.bic
                              for m in c.names}
    # refined BIC of each set: itself, or itself plus one negligible effect
    refined = {c.names: c.bic for c in cands}
    for c in cands:
        c.relevance = {}
        if not c.names or c.delta_bic <= 0:
            continue
        c.relevance = {m: relevance(r, c, m, by_names[tuple(x for x in c.names if x != m)].params)
                       for m in c.names}
        for m, rel in c.relevance.items():
            if rel < RELEVANCE_MIN:
                rest = tuple(x for x in c.names if x != m)
                refined[rest] = min(refined[rest], c.bic)
    for c in cands:
        c.score = refined[c.names]
    for c in cands:
        low = {m: v for m, v in c.relevance.items() if v < RELEVANCE_MIN}
        supported = all(refined[tuple(x for x in c.names if x != m)] - c.score > THRESHOLD
                        for m in c.names)
        c.at_bound = [m for m in c.names if coords is not None and coords[m].at_bound(c.params[m])]
        c.valid = not c.names or (not low and supported and not c.at_bound)
        if low and supported:
            for m, v in low.items():
                negligible[m] = min(v, negligible.get(m, np.inf))
    return sorted([c for c in cands if c.valid], key=lambda c: c.score)


#: effects that re-fit a nominal parameter rather than name missing physics
NOMINAL_PARAMETERS = ("pole_error",)


def _prefer_physics(valid: list[Candidate]) -> list[Candidate]:
    """A nominal-parameter fit may not stand in for physics another entry names:
    a set with ``pole_error`` ranks first only when it beats every valid set without one by
    more than ``TIE``; otherwise the physical set leads (and the nominal one stays a tied
    alternative when within ``TIE``)."""
    if not valid or not any(n in NOMINAL_PARAMETERS for n in valid[0].names):
        return valid
    physical = [c for c in valid if c.names and not any(n in NOMINAL_PARAMETERS for n in c.names)]
    if physical and physical[0].score - valid[0].score < TIE:
        lead = physical[0]
        return [lead] + [c for c in valid if c is not lead]
    return valid


def _folds(r: Replay) -> list[np.ndarray]:
    """Two folds of alternating contiguous windows (never shuffled samples)."""
    idx = np.arange(r.nw)
    return [idx % 2 == 0, idx % 2 == 1]


def heldout_sse(r: Replay, cand: Candidate, coords) -> tuple[float, int]:
    """Cross-fitted SSE of ``cand``: each fold scored with parameters fitted on the other."""
    total, n = 0.0, 0
    for k, test in enumerate(_folds(r)):
        train = ~test
        if cand.names:
            if len(cand.names) == 1:
                name = cand.names[0]
                f: Fit = fit_one(r, name, coords, rows=train, start=cand.params[name], local=True)
            else:
                f = fit_set(r, cand.names, coords, start=cand.params, rows=train, passes=1,
                            local=True)
            params = f.params
            n += f.n_eval
        else:
            params = {}
        total += r.sse(params, test)
        n += 1
    return total, n


def _confirm(r: Replay, best: Candidate, singles, nominal, coords, scale: float = 1.0):
    """Held-out check of ``best``; drop members that do not generalise (repeat on the rest)."""
    n_eval = 0
    dropped = []
    sigma2 = best.sse / r.n_samples / scale  # chi-square units, effective samples
    ho0, k = heldout_sse(r, nominal, coords)
    n_eval += k
    gains: dict[str, float] = {}
    while best.names:
        ho_best, k = heldout_sse(r, best, coords)
        n_eval += k
        bad = None
        for name in best.names:
            rest = tuple(x for x in best.names if x != name)
            if rest:
                ho_rest, k = heldout_sse(r, singles[rest[0]], coords)
                n_eval += k
            else:
                ho_rest = ho0
            gains[name] = (ho_rest - ho_best) / sigma2
            if gains[name] < HELDOUT_MIN and bad is None:
                bad = name
        if bad is None:
            break
        dropped.append(bad)
        rest = tuple(x for x in best.names if x != bad)
        best = singles[rest[0]] if rest else nominal
        gains = {}
    ho_after = heldout_sse(r, best, coords)[0] if best.names else ho0
    return {"sse_before": ho0, "sse_after": ho_after, "gain_chi2": gains}, best, n_eval, dropped
