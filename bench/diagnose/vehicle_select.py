"""Fit and select vehicle-level effects: screen by sensitivities, refine by Gauss-Newton on
batches of perturbed vehicles, forward selection by BIC, held-out confirmation.

Usage::

    ex = explain_vehicle(replay)      # VehicleExplanation: verdict, best, alternatives, table

Speed (the budget: 30 s of CPU for a 60 s, 200 Hz flight): most candidates change few
parameters, so every step is one *batch* simulation of many perturbed vehicles at once
(:meth:`VehicleReplay.simulate`, vectorised over vehicles x windows):

* screen: the residual's finite-difference sensitivity to every smooth parameter at the nominal
  vehicle (one batch), then each entry's linearised least-squares fit -- its predicted
  likelihood gain ranks it; non-smooth entries (limits, play, quantisers) and the delays (side
  minima) are evaluated on grids (a few batches);
* the best singles are refined jointly in one Gauss-Newton loop (each iteration one batch of
  their finite differences and one of the trial steps; non-smooth members by local grids);
* forward steps: at each of the best singles (and then the best pair) the sensitivities of every
  other entry are screened again and the best extensions refined -- so a second effect that
  explains nothing alone is still found next to a dominant one.

Selection rules (the single-axis ones of :mod:`bench.diagnose.select`, same constants):
BIC with the per-output concentrated likelihood sum_i n_i ln(SSE_i / n_i), on the AR(1)
effective sample size of each output once the best set is known; every member of a set must
be worth ``THRESHOLD``; a member that changes the prediction by less than ``RELEVANCE_MIN`` of
the window's signal in every window is negligible; an estimate within the margin of a search
bound does not fit (:data:`bench.diagnose.vehicle_catalogue.BOUND_MARGIN`) and is never
reported; a member must explain at least :data:`SHARE_MIN` of the support of the set's strongest
other member (an entry's approximation of a big effect leaves a structured remainder that another
entry can always fit a little of); a set must beat every set made of part of it and negligible
members (:func:`_negligible_rival`); the best set is confirmed on held-out alternate windows;
other valid sets within ``TIE`` make the verdict ``indistinguishable``, and so do entries the
record cannot tell apart (identical screens: :func:`_distinct`).  Re-fitted on contiguous
segments, the best set must hold with one value per parameter (:func:`drift`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bench.diagnose.select import HELDOUT_MIN, RELEVANCE_MIN, RHO_MIN, THRESHOLD, TIE
from bench.diagnose.vehicle_catalogue import Entry, apply, vehicle_entries
from bench.diagnose.vehicle_replay import VehicleReplay, subset

#: refined singles, forward extensions per step, sets carried from a step (ours)
TOP_SINGLES = 8
TOP_EXTENSIONS = 4
FORWARD_FROM = 2
#: best grid-searched singles refined besides the top ones (ours)
GRID_SINGLES = 3
#: the first (short-window) search only seeds the second: fewer singles, one forward step from
#: the best, shorter refinement (ours)
SEED_BUDGET = {"singles": 5, "extensions": 3, "forward_from": 1, "iterations": 2}
MAX_EFFECTS = 3
GN_ITERATIONS = 4
#: the screen's sensitivities on every n-th window (ours)
SCREEN_EVERY = 2
#: window of the first, robust search [s] (ours)
SHORT_WINDOW_S = 0.25
#: smallest share of the strongest other member's support (BIC drop) that a member of a set must
#: explain (ours).  No entry reproduces the truth's physics exactly (a limit or play acts
#: between samples, a friction model is smoothed, the truth integrates at 1 kHz), and what it
#: leaves is structured and scales with the effect, so some other entry always picks a little
#: of it up.  Calibrated on the vehicle truth's development twins (never the concealed set):
#: spurious companions of a dominant effect explained 0.02-4.6 % of its support (6 of 9 below
#: 1 %), true second effects 4.2-8.2 % or far more (docs/diagnose.md).
SHARE_MIN = 0.02


@dataclass
class VCandidate:
    """One fitted set of vehicle entries."""

    entries: tuple
    z: tuple
    sse: np.ndarray  # unweighted SSE per output
    bic: float = 0.0
    delta_bic: float = 0.0
    member_delta_bic: dict = field(default_factory=dict)
    valid: bool = False
    status: str = "unsupported"
    relevance: dict = field(default_factory=dict)
    at_bound: list = field(default_factory=list)

    @property
    def effects(self) -> tuple:
        """The set's effects (without the nominal's re-fitted known quantities)."""
        return tuple(e for e in self.entries if not e.nuisance)

    @property
    def labels(self) -> tuple:
        return tuple(e.label for e in self.effects)

    @property
    def k(self) -> int:
        return sum(e.k for e in self.effects)

    def key(self) -> frozenset:
        return frozenset(self.labels)

    def fx(self, base):
        return apply(self.entries, self.z, base)


@dataclass
class VehicleExplanation:
    verdict: str
    best: VCandidate
    nominal: VCandidate
    alternatives: list
    candidates: list
    heldout: dict
    dropped: list
    n_eval: int
    n_eff: np.ndarray
    entries: list
    negligible: dict = field(default_factory=dict)
    #: windowed refits of the found effects (see :func:`drift`)
    trends: dict = field(default_factory=dict)
    #: best-set members the record cannot tell from other entries: {label: [labels]}
    equivalent: dict = field(default_factory=dict)
    #: does the best set hold with one value per parameter over the record (see :func:`drift`)
    consistency: dict = field(default_factory=dict)


class Search:
    """Batched evaluations, scores and Gauss-Newton refinement on one replay."""

    def __init__(self, r: VehicleReplay, iterations: int | None = None):
        self.r = r
        #: Gauss-Newton passes of :meth:`refine` unless told
        self.iterations = iterations or GN_ITERATIONS
        self.n_eff = np.full(r.p, float(r.n_scored))
        self.n_eval = 0
        #: entries this record cannot tell apart from a ranked one: {kept label: [labels]}
        self.equivalent: dict[str, list[str]] = {}

    # -- evaluation ---------------------------------------------------------------------------
    def residuals(self, sets: list[tuple[tuple, tuple]], r: VehicleReplay | None = None):
        r = r or self.r
        fxs = [apply(entries, zs, r.base) for entries, zs in sets]
        self.n_eval += len(fxs)
        return r.residuals(fxs)

    def loglik(self, sse: np.ndarray) -> float:
        """-2 ln L (concentrated per output, up to a constant) on the effective samples."""
        return float(np.sum(self.n_eff * np.log(np.maximum(sse, 1e-300) / self.r.n_used)))

    def bic(self, sse: np.ndarray, k: int) -> float:
        return self.loglik(sse) + k * np.log(float(np.sum(self.n_eff)))

    def candidate(self, entries, zs, R) -> VCandidate:
        c = VCandidate(tuple(entries), tuple(np.asarray(z, float) for z in zs),
                       self.r.sse_outputs(R[None])[0])
        return c

    # -- linear screen ------------------------------------------------------------------------
    def screen(self, at: VCandidate, R0: np.ndarray, entries: list[Entry], *,
               every: int = SCREEN_EVERY) -> dict:
        """Predicted -2 ln L of ``at`` extended by each smooth entry (linearised fit), with
        the sensitivities taken on every ``every``-th window (a ranking needs no more), the
        likelihood scaled back to all windows.  Returns ``{label: (-2 ln L, z, |J|)}``."""
        sets = []
        for e in entries:
            for j in range(e.k):
                z = np.array(e.absent, float)
                z[j] += e.fd[j]
                sets.append((at.entries + (e,), at.z + (z,)))
        if not sets:
            return {}
        r = self.r
        mask = np.arange(r.nw) % every == 0 if every > 1 and r.nw >= 4 * every else \
            np.ones(r.nw, bool)
        rs = subset(r, mask) if not mask.all() else r
        scale = r.nw / rs.nw
        R0s = R0[mask]
        Rs = self.residuals(sets, rs)
        out = {}
        i = 0
        for e in entries:
            J = np.stack([(Rs[i + j] - R0s).reshape(-1) / e.fd[j] for j in range(e.k)], axis=1)
            i += e.k
            dz = self._step(J, R0s.reshape(-1))
            dz = e.clip(np.array(e.absent) + dz) - np.array(e.absent)
            pred = R0s.reshape(-1) + J @ dz
            sse = rs.sse_outputs(pred.reshape(1, *R0s.shape))[0] * scale
            out[e.label] = (self.loglik(sse), np.array(e.absent) + dz,
                            float(np.linalg.norm(J) * np.sqrt(scale)))
        return out

    @staticmethod
    def _step(J: np.ndarray, r0: np.ndarray, lam: float = 1e-6) -> np.ndarray:
        """Gauss-Newton step minimising ||r0 + J dz|| (Levenberg damping ``lam``)."""
        JtJ = J.T @ J
        d = np.diag(JtJ).copy()
        d[d <= 0] = 1.0
        A = JtJ + lam * np.diag(d)
        try:
            return -np.linalg.solve(A, J.T @ r0)
        except np.linalg.LinAlgError:
            return -np.linalg.lstsq(J, r0, rcond=1e-10)[0]

    # -- refinement ---------------------------------------------------------------------------
    def refine(self, sets: list[tuple[tuple, tuple]], *, iterations: int | None = None,
               r: VehicleReplay | None = None) -> list[tuple[tuple, np.ndarray]]:
        """Gauss-Newton (and local grids for non-smooth members) on several sets at once.

        Returns the refined coordinates and weighted residuals per set.
        """
        r = r or self.r
        iterations = iterations or self.iterations
        if not sets:
            return []
        cur = [(tuple(ent), tuple(np.array(z, float) for z in zs)) for ent, zs in sets]
        R = self.residuals(cur, r)
        cost = np.sum(R.reshape(len(cur), -1) ** 2, axis=1)
        active = np.ones(len(cur), bool)
        lam = np.full(len(cur), 1e-6)
        for it in range(iterations):
            # local grids for non-smooth members
            trial, owner = [], []
            for i, (ent, zs) in enumerate(cur):
                if not active[i]:
                    continue
                for m, e in enumerate(ent):
                    if e.smooth:
                        continue
                    g = e.grid()
                    if not zs[m][0] > 0:
                        continue
                    ratio = g[1] / g[0]  # geometric grids: local factors, halved each pass
                    vals = zs[m][0] * ratio ** (0.5 ** it * np.linspace(-1, 1, 5))
                    for v in e.clip(vals):
                        z2 = list(zs)
                        z2[m] = np.array([v])
                        trial.append((ent, tuple(z2)))
                        owner.append(i)
            if trial:
                Rt = self.residuals(trial, r)
                ct = np.sum(Rt.reshape(len(trial), -1) ** 2, axis=1)
                for j, i in enumerate(owner):
                    if ct[j] < cost[i]:
                        cur[i], cost[i], R[i] = trial[j], ct[j], Rt[j]
            # Gauss-Newton on the smooth members
            fd_sets, fd_meta = [], []
            for i, (ent, zs) in enumerate(cur):
                if not active[i]:
                    continue
                for m, e in enumerate(ent):
                    if not e.smooth:
                        continue
                    for j in range(e.k):
                        z2 = [np.array(z) for z in zs]
                        step = e.fd[j] if z2[m][j] + e.fd[j] <= e.hi[j] else -e.fd[j]
                        z2[m][j] += step
                        fd_sets.append((ent, tuple(z2)))
                        fd_meta.append((i, m, j, step))
            if not fd_sets:
                break
            Rf = self.residuals(fd_sets, r)
            cols: dict[int, list] = {}
            for q, (i, m, j, step) in enumerate(fd_meta):
                cols.setdefault(i, []).append(((Rf[q] - R[i]).reshape(-1) / step, m, j))
            trial, owner = [], []
            for i, cl in cols.items():
                J = np.stack([c[0] for c in cl], axis=1)
                dz = self._step(J, R[i].reshape(-1), lam[i])
                ent, zs = cur[i]
                z2 = [np.array(z) for z in zs]
                for d, (m, j) in zip(dz, [(c[1], c[2]) for c in cl]):
                    z2[m][j] += d
                z2 = [ent[m].clip(z) for m, z in enumerate(z2)]
                trial.append((ent, tuple(z2)))
                owner.append(i)
            Rt = self.residuals(trial, r)
            ct = np.sum(Rt.reshape(len(trial), -1) ** 2, axis=1)
            for j, i in enumerate(owner):
                if ct[j] < cost[i] * (1 - 1e-9):
                    gain = (cost[i] - ct[j]) / max(cost[i], 1e-300)
                    cur[i], cost[i], R[i] = trial[j], ct[j], Rt[j]
                    lam[i] = max(lam[i] * 0.1, 1e-6)
                    active[i] = gain > 1e-7
                else:  # Levenberg-Marquardt: a shorter, steeper step next time
                    lam[i] *= 30.0
                    active[i] = lam[i] < 1e4
            if not active.any():
                break
        return [(cur[i][1], R[i]) for i in range(len(cur))]


def _grid_singles(s: Search, entries: list[Entry], ll0: float, *, delays_only=False,
                  at: VCandidate | None = None) -> dict:
    """Best grid point of each non-smooth entry and of each delay (its cost has side minima):
    ``{label: (gain in -2 ln L over the nominal, z)}``."""
    sets, meta = [], []
    for e in entries:
        if e.name == "input_delay":
            vals = np.arange(0.0, e.hi[0] + 1e-9, 0.02)
        elif e.smooth or delays_only:
            continue
        else:
            vals = e.grid()
        for v in vals:
            sets.append(((at.entries if at else ()) + (e,),
                         (at.z if at else ()) + (np.array([v]),)))
            meta.append(e.label)
    if not sets:
        return {}
    Rs = s.residuals(sets)
    sse = s.r.sse_outputs(Rs)
    best: dict = {}
    for j, lab in enumerate(meta):
        gain = ll0 - s.loglik(sse[j])
        if lab not in best or gain > best[lab][0]:
            best[lab] = (gain, sets[j][1][-1])
    return best


def _search(s: Search, entries: list[Entry], by_label: dict, seeds=(), grid=None,
            max_effects: int = MAX_EFFECTS, nuisance=(), budget: dict | None = None):
    """Screen, refine and extend on one replay (see the module docstring).

    ``seeds``: sets ``(entries, z)`` found on another replay (the short windows), refined here
    from their estimates; ``grid``: that replay's grid results for the non-smooth entries
    (only the delays are searched on a grid again); ``nuisance``: entries of the nominal model
    re-fitted with every set (a stated sensor lag within its accuracy) and never counted as
    effects.  Returns (candidates by key, residual by key, nominal, grid results).
    """
    budget = budget or {}
    top_singles = budget.get("singles", TOP_SINGLES)
    top_ext = budget.get("extensions", TOP_EXTENSIONS)
    forward_from = budget.get("forward_from", FORWARD_FROM)
    nuisance = tuple(nuisance)
    nz = tuple(np.array(e.absent, float) for e in nuisance)
    if nuisance:
        (nz, R0), = s.refine([(nuisance, nz)])
    else:
        R0 = s.residuals([((), ())])[0]
    nominal = s.candidate(nuisance, nz, R0)
    smooth = [e for e in entries if e.smooth]
    ll0 = s.loglik(nominal.sse)
    start, fits = [], []
    if seeds:
        # the short windows' sets, refined here; if one holds up, the forward steps from it
        # screen every entry where it matters (at the nominal vehicle the long windows'
        # sensitivities are poor when something big is missing)
        start = [(tuple(ent), tuple(zs)) for ent, zs in seeds]
        fits = s.refine(start)
    strong = any(ll0 - s.loglik(s.r.sse_outputs(R[None])[0]) > THRESHOLD for _, R in fits)
    lin = {}
    if not strong:
        lin = s.screen(nominal, R0, smooth)
        if grid is None:
            grid = _grid_singles(s, entries, ll0, at=nominal)
        else:  # the non-smooth entries' grids from the short windows; the delays again
            grid = {**{k: v for k, v in grid.items() if by_label[k].name != "input_delay"},
                    **_grid_singles(s, entries, ll0, delays_only=True, at=nominal)}
    grid = grid or {}
    # entries whose whole range cannot move the residual by the noise are not identifiable here
    reach = {lab: v[2] * max(h - l for h, l in zip(by_label[lab].hi, by_label[lab].lo)) / 2
             for lab, v in lin.items()}
    if not strong:
        ranked = [(ll0 - ll, lab, z) for lab, (ll, z, _) in lin.items() if reach[lab] >= 3.0]
        for lab, (gain, z) in grid.items():
            prev = next((x for x in ranked if x[1] == lab), None)
            if prev is None or gain > prev[0]:
                ranked = [x for x in ranked if x[1] != lab] + [(gain, lab, z)]
        ranked.sort(key=lambda x: -x[0])
        ranked = _distinct(ranked, lin, by_label, s.equivalent)
        have = {frozenset(e.label for e in ent if not e.nuisance) for ent, _ in start}
        picked = [x for x in ranked if x[0] > THRESHOLD
                  and frozenset((x[1],)) not in have][:top_singles]
        # and the best grid entries (limits, play, quantisers), whose single-point gains a
        # smooth effect's linearised fit tends to outrank (a deadzone reads as a gain at first)
        nonsmooth = sorted(((g, lab, z) for lab, (g, z) in grid.items()
                            if not by_label[lab].smooth and g > THRESHOLD), key=lambda x: -x[0])
        picked += [x for x in nonsmooth if x not in picked][:GRID_SINGLES]
        singles = [(nuisance + (by_label[lab],), nominal.z + (np.asarray(z),))
                   for gain, lab, z in picked]
        start += singles
        fits += s.refine(singles)
    cands: dict[frozenset, VCandidate] = {nominal.key(): nominal}
    residual_of = {nominal.key(): R0}
    for (ent, _), (zs, R) in zip(start, fits):
        c = s.candidate(ent, zs, R)
        cands[c.key()] = c
        residual_of[c.key()] = R
    multi = [c for c in cands.values() if len(c.effects) > 1]
    if multi:
        _fit_rests(s, cands, residual_of, multi, by_label)
    _score(s, list(cands.values()), nominal, residual_of)
    # -- forward steps from the best singles (and the seeded sets), then from the best pair
    frontier = sorted([c for c in cands.values() if c.effects and c.delta_bic > THRESHOLD
                       and not c.at_bound], key=lambda c: c.bic)
    frontier = [c for c in frontier if len(c.effects) == 1][:forward_from] + \
        [c for c in frontier if len(c.effects) > 1 and c.valid][:1]
    for _ in range(2, max_effects + 1):
        new_sets = []
        for base_c in frontier:
            if len(base_c.effects) >= max_effects:
                continue
            Rb = residual_of[base_c.key()]
            have = set(base_c.labels)
            others = [e for e in smooth if e.label not in have and reach.get(e.label, 3.0) >= 3.0
                      and _compatible(base_c.entries, e)]
            ext = s.screen(base_c, Rb, others)
            llb = s.loglik(base_c.sse)
            best_ext = [(llb - v[0], lab, v[1]) for lab, v in ext.items() if v[0] < llb - 2.0]
            # grid entries (non-smooth, delays): their single grid gain and optimum as the start
            for lab, (gain, z) in grid.items():
                if gain > THRESHOLD and lab not in have and _compatible(base_c.entries, by_label[lab]):
                    best_ext.append((gain, lab, z))
            best_ext.sort(key=lambda x: -x[0])
            best_ext = _distinct(best_ext, ext, by_label, s.equivalent)
            for _, lab, z in best_ext[:top_ext]:
                key = frozenset(have | {lab})
                if key in cands or any(_labels(x[0]) == key for x in new_sets):
                    continue
                new_sets.append((base_c.entries + (by_label[lab],), base_c.z + (np.asarray(z),)))
        if not new_sets:
            break
        fits = s.refine(new_sets)
        added = []
        for (ent, _), (zs, R) in zip(new_sets, fits):
            c = s.candidate(ent, zs, R)
            cands[c.key()] = c
            residual_of[c.key()] = R
            added.append(c)
        _fit_rests(s, cands, residual_of, added, by_label)
        _score(s, list(cands.values()), nominal, residual_of)
        frontier = sorted([c for c in added if c.valid], key=lambda c: c.bic)[:1]
        if not frontier:
            break
    return cands, residual_of, nominal, grid


def explain_vehicle(r: VehicleReplay, *, short: VehicleReplay | None = None,
                    names: list[str] | None = None, nuisance=()) -> VehicleExplanation:
    """Fit the vehicle catalogue on ``r`` and decide (see the module docstring).

    ``short``: the same record on short windows (:data:`SHORT_WINDOW_S`), searched first.  A
    large effect (a 15 % weak motor turns the nominal vehicle over within a 1 s window) leaves
    the long windows' nominal trajectory far outside where its sensitivities mean anything;
    on short windows it drifts little, the screen names it and the estimate seeds the long
    windows, which then have the power for the small effects and make the decision.
    """
    entries = vehicle_entries(r)
    if names:
        entries = [e for e in entries if e.name in names]
    by_label = {e.label: e for e in entries}
    seeds = []
    grid = None
    n_eval = 0
    if short is not None:
        # every second short window: the first search looks for what is big
        ss = Search(subset(short, np.arange(short.nw) % 2 == 0) if short.nw >= 16 else short,
                    iterations=SEED_BUDGET["iterations"])
        cs, _, _, grid = _search(ss, entries, by_label, max_effects=2, nuisance=nuisance,
                                 budget=SEED_BUDGET)
        n_eval += ss.n_eval
        seeds = [(c.entries, c.z) for c in sorted(cs.values(), key=lambda c: c.bic)
                 if c.effects and c.delta_bic > THRESHOLD][:SEED_BUDGET["singles"]]
    s = Search(r)
    if short is not None:
        s.equivalent = ss.equivalent
    cands, residual_of, nominal, _ = _search(s, entries, by_label, seeds, grid, nuisance=nuisance)
    R0 = residual_of[nominal.key()]
    allc = list(cands.values())
    _score(s, allc, nominal, residual_of)
    best = _best(allc, nominal)
    # misspecification guard: effective sample size per output from the best set's residual
    rho = _lag1(r, residual_of.get(best.key(), R0))
    if np.any(rho > RHO_MIN):
        s.n_eff = r.n_scored * (1 - np.clip(rho, 0, 0.99)) / (1 + np.clip(rho, 0, 0.99))
        _score(s, allc, nominal, residual_of)
        best = _best(allc, nominal)
    heldout, best, dropped = _confirm(s, best, cands, nominal, residual_of, by_label)
    alternatives = []
    if best.effects:
        alternatives = [c for c in allc if c.valid and c is not best and c.effects
                        and c.bic - best.bic < TIE and not (c.key() < best.key())
                        and not (c.key() > best.key())]
    # a member the record cannot tell from another entry (identical screens) is a tie too
    equivalent = {lab: s.equivalent[lab] for lab in best.labels if s.equivalent.get(lab)}
    verdict = "no_missing_physics" if not best.effects else (
        "indistinguishable" if alternatives or equivalent else "mismatch")
    negligible = {}
    for c in allc:
        for lab, v in c.relevance.items():
            if v < RELEVANCE_MIN and c.member_delta_bic.get(lab, 0) > THRESHOLD:
                negligible[lab] = min(v, negligible.get(lab, np.inf))
    trends, consistency = drift(s, best, nominal) if best.effects else ({}, {})
    return VehicleExplanation(verdict, best, nominal, alternatives, allc, heldout, dropped,
                              s.n_eval + n_eval, s.n_eff, entries, negligible, trends, equivalent,
                              consistency)


#: segments of the windowed refits that look for a drift (ours)
DRIFT_SEGMENTS = 4
#: a best set whose per-segment refits gain more than this share of what the set gains over
#: the nominal (and significantly, by BIC) is no constant physics: ``unexplained`` (ours,
#: calibrated on the development twins, docs/diagnose.md)
CONSISTENCY_RATIO = 0.1


def drift(s: Search, best: VCandidate, nominal: VCandidate) -> tuple[dict, dict]:
    """Windowed refits of the found effects: does a parameter change during the record?

    The record's windows are cut into :data:`DRIFT_SEGMENTS` contiguous segments and the best
    set is re-fitted on each (two Gauss-Newton passes from its estimate).  Per numeric
    parameter, a straight line through the segment estimates against time; its slope is a drift
    when it is both significant (|t| > 4 on the segment-to-segment scatter, ours) and relevant
    (the parameter moves by more than 10 % of its value, or 5 ms for a delay, over the record:
    the contract's accuracy).

    The same refits decide whether the set is a constant physics at all: their likelihood gain
    beyond the pooled fit must not be both significant (above a BIC penalty for the extra
    parameters) and more than :data:`CONSISTENCY_RATIO` of the set's own gain over ``nominal``.

    Returns
    -------
    trends : dict
        ``{label: {"segments": [[t, value], ...], "slope_per_s[key]", "drifts", "summary"}}``
        (``t`` [s], values in the parameter's unit).
    consistency : dict
        ``gain_set``, ``gain_split``, ``penalty`` (-2 ln L units), ``ratio``, ``inconsistent``
        and ``changes`` (each parameter's range over the segments, for the summary).
    """
    r = s.r
    if r.nw < 4 * DRIFT_SEGMENTS:
        return {}, {}
    edges = np.linspace(0, r.nw, DRIFT_SEGMENTS + 1).round().astype(int)
    t_mid, fits = [], []
    sse = {"nominal": 0.0, "pooled": 0.0, "split": 0.0}
    for a, b in zip(edges[:-1], edges[1:]):
        mask = np.zeros(r.nw, bool)
        mask[a:b] = True
        sub = subset(r, mask)
        (zs, R), = s.refine([(best.entries, best.z)], iterations=2, r=sub)
        R_nom, R_pool = s.residuals([(nominal.entries, nominal.z), (best.entries, best.z)], sub)
        sse["split"] = sse["split"] + sub.sse_outputs(R[None])[0]
        sse["pooled"] = sse["pooled"] + sub.sse_outputs(R_pool[None])[0]
        sse["nominal"] = sse["nominal"] + sub.sse_outputs(R_nom[None])[0]
        fits.append(zs)
        t_mid.append(float(r.rec.t[r.starts[(a + b - 1) // 2] + r.L // 2]))
    gain_set = s.loglik(sse["nominal"]) - s.loglik(sse["pooled"])
    gain_split = s.loglik(sse["pooled"]) - s.loglik(np.minimum(sse["split"], sse["pooled"]))
    penalty = best.k * (DRIFT_SEGMENTS - 1) * np.log(float(np.sum(s.n_eff)))
    ratio = gain_split / max(gain_set, 1e-12)
    consistency = {"segments": DRIFT_SEGMENTS, "gain_set": round(float(gain_set), 3),
                   "gain_split": round(float(gain_split), 3), "penalty": round(float(penalty), 3),
                   "ratio": round(float(ratio), 6),
                   "inconsistent": bool(gain_split - penalty > THRESHOLD
                                        and ratio > CONSISTENCY_RATIO),
                   "changes": []}
    t = np.array(t_mid)
    span = float(r.rec.t[r.used][-1] - r.rec.t[r.used][0])
    out = {}
    for m, e in enumerate(best.entries):
        if e.nuisance:
            continue
        vals = [e.values(z[m]) for z in fits]
        whole = e.values(best.z[m])
        info = {"segments": {}, "drifts": False}
        parts = []
        for key in e.keys:
            v = np.array([float(x[key]) for x in vals])
            if not np.all(np.isfinite(v)):
                continue
            A = np.vstack([np.ones_like(t), t - t.mean()]).T
            coef, res, *_ = np.linalg.lstsq(A, v, rcond=None)
            dof = max(len(v) - 2, 1)
            s2 = float(np.sum((v - A @ coef) ** 2)) / dof
            se = np.sqrt(s2 / max(np.sum((t - t.mean()) ** 2), 1e-300))
            slope = float(coef[1])
            tstat = abs(slope) / se if se > 0 else np.inf
            move = abs(slope) * span
            tol = 0.005 if e.name == "input_delay" else 0.1 * max(abs(float(whole[key])), 1e-12)
            drifts = bool(tstat > 4.0 and move > tol)
            info["segments"][key] = [[round(float(ti), 3), round(float(vi), 9)] for ti, vi in zip(t, v)]
            consistency["changes"].append(f"{e.label} {key} {v.min():.4g} to {v.max():.4g}")
            info[f"slope_per_s[{key}]"] = round(slope, 12)
            if drifts:
                info["drifts"] = True
                parts.append(f"{key} {v[0]:.4g} at {t[0]:.0f} s -> {v[-1]:.4g} at {t[-1]:.0f} s "
                             f"({slope:+.3g}/s)")
        info["summary"] = "; ".join(parts) if parts else "no drift over the record"
        out[e.label] = info
    return out, consistency


def _distinct(ranked: list, lin: dict, by_label: dict, equivalent: dict) -> list:
    """Drop from ``ranked`` (gain, label, z) each entry whose screen is identical to a better
    one of the same kind (a lag on motor 1 or on motor 2 of an altitude rig flown on the
    collective alone): the record cannot tell them apart, so they would only crowd the others
    out of the refined singles.  The dropped labels go to ``equivalent`` under the kept one."""
    out, seen = [], []
    for gain, lab, z in ranked:
        e = by_label[lab]
        sig = (e.name, gain, lin[lab][2] if lab in lin else None, np.atleast_1d(z))
        twin = next((k for k, sg in seen if sg[0] == sig[0] and _same(sg[1], sig[1])
                     and (sg[2] is None) == (sig[2] is None)
                     and (sig[2] is None or _same(sg[2], sig[2]))
                     and sg[3].shape == sig[3].shape and np.allclose(sg[3], sig[3], rtol=1e-6)),
                    None)
        if twin is None:
            seen.append((lab, sig))
            out.append((gain, lab, z))
        else:
            equivalent.setdefault(twin, []).append(lab)
    return out


def _same(a: float, b: float, rtol: float = 1e-6) -> bool:
    return abs(a - b) <= rtol * max(abs(a), abs(b), 1e-12)


def _labels(entries) -> frozenset:
    return frozenset(e.label for e in entries if not e.nuisance)


def _compatible(entries: tuple, e: Entry) -> bool:
    """One entry per effect and part (two delays on one axis make no sense)."""
    return all(x.label != e.label for x in entries)


def _fit_rests(s: Search, cands, residual_of, added, by_label) -> None:
    """Fit every set-minus-one-member a member's support needs: those not fitted yet, and those
    fitted before whose BIC a set claims to beat by the threshold -- re-fitted from the set's own
    estimate (a rest that converged elsewhere would credit the member with what the rest's own
    parameters fit better: a 0.03 % yaw gain "supported" next to yaw drag)."""
    todo = []
    for c in added:
        if _hopeless(s, c, cands):
            continue
        b = s.bic(c.sse, c.k)
        for m in range(len(c.entries)):
            if c.entries[m].nuisance:
                continue
            ent = c.entries[:m] + c.entries[m + 1:]
            key = _labels(ent)
            if any(_labels(x[0]) == key for x in todo):
                continue
            old = cands.get(key)
            if old is not None and s.bic(old.sse, old.k) - b <= THRESHOLD:
                continue  # already beats the set's claim: the member is not supported anyway
            todo.append((ent, c.z[:m] + c.z[m + 1:]))
    if not todo:
        return
    fits = s.refine(todo, iterations=3)
    for (ent, _), (zs, R) in zip(todo, fits):
        c = s.candidate(ent, zs, R)
        old = cands.get(c.key())
        if old is None or np.sum(c.sse / s.r.sigma ** 2) < np.sum(old.sse / s.r.sigma ** 2):
            cands[c.key()] = c
            residual_of[c.key()] = R


def _hopeless(s: Search, c: VCandidate, cands) -> bool:
    """A set that some already-fitted rest beats or matches within the threshold cannot be
    valid: its other rests need not be fitted."""
    b = s.bic(c.sse, c.k)
    for e in c.effects:
        rest = cands.get(c.key() - {e.label})
        if rest is not None and s.bic(rest.sse, rest.k) - b <= THRESHOLD:
            return True
    return False


def _lag1(r: VehicleReplay, R: np.ndarray) -> np.ndarray:
    """Lag-1 autocorrelation of each output's residual (within windows)."""
    Rw = R.reshape(r.nw, r.p, r.L)
    num = np.sum(Rw[:, :, 1:] * Rw[:, :, :-1], axis=(0, 2))
    den = np.sum(Rw * Rw, axis=(0, 2))
    return num / np.maximum(den, 1e-300)


def relevance(r: VehicleReplay, R_with: np.ndarray, R_without: np.ndarray) -> float:
    """Largest per-window, per-output change of the prediction between two sets, relative to
    the window's own signal variation (each window keeps its own free response)."""
    d = (R_with - R_without).reshape(r.nw, r.p, r.L) * r.sigma[None, :, None]
    y = r.Yw.transpose(1, 0, 2)  # (nw, p, L)
    num = np.sqrt(np.sum(d * d, axis=2))
    den = np.sqrt(np.sum((y - y.mean(axis=2, keepdims=True)) ** 2, axis=2))
    return float(np.max(num / np.maximum(den, 1e-12)))


def _held_key(c: VCandidate, e: Entry) -> tuple:
    return (c.key(), e.label, tuple(float(v) for z in c.z for v in np.atleast_1d(z)))


def _held(s: Search, cands: list[VCandidate], residual_of, cache: dict) -> None:
    """Residuals of each supported multi-effect set with one member removed and the others held
    at the set's values (for :func:`relevance`), batched and cached by (set, member)."""
    todo, keys = [], []
    for c in cands:
        if len(c.effects) < 2 or c.delta_bic <= 0:
            continue
        for m, e in enumerate(c.entries):
            if e.nuisance or _held_key(c, e) in cache:
                continue
            todo.append((c.entries[:m] + c.entries[m + 1:], c.z[:m] + c.z[m + 1:]))
            keys.append(_held_key(c, e))
    if todo:
        for k, R in zip(keys, s.residuals(todo)):
            cache[k] = R


def _score(s: Search, cands: list[VCandidate], nominal: VCandidate, residual_of) -> None:
    """BIC, support, relevance, bound and validity of every candidate.

    A member's relevance is the smaller of the prediction's change against the set's rest
    re-fitted (a pair that only re-parametrises one effect changes little) and against the
    rest held at the set's own values (a sub-percent member that lets the rest move along a
    flat valley changes little too)."""
    by_key = {c.key(): c for c in cands}
    for c in cands:
        c.bic = s.bic(c.sse, c.k)
    for c in cands:
        c.delta_bic = nominal.bic - c.bic
    cache = s.__dict__.setdefault("_held_cache", {})
    _held(s, cands, residual_of, cache)
    for c in cands:
        c.delta_bic = nominal.bic - c.bic
        c.member_delta_bic = {}
        c.relevance = {}
        c.at_bound = [e.label for e, z in zip(c.entries, c.z) if not e.nuisance and e.at_bound(z)]
        for e in c.effects:
            rest = by_key.get(c.key() - {e.label})
            c.member_delta_bic[e.label] = (rest.bic - c.bic) if rest is not None else -np.inf
            if rest is not None and c.key() in residual_of and rest.key() in residual_of \
                    and c.member_delta_bic[e.label] > 0:
                c.relevance[e.label] = relevance(s.r, residual_of[c.key()], residual_of[rest.key()])
                held = cache.get(_held_key(c, e))
                if held is not None:
                    c.relevance[e.label] = min(c.relevance[e.label],
                                               relevance(s.r, residual_of[c.key()], held))
        supported = all(v > THRESHOLD for v in c.member_delta_bic.values())
        low = [lab for lab, v in c.relevance.items() if v < RELEVANCE_MIN]
        if not c.effects:
            c.valid, c.status = True, "valid"
        elif c.at_bound:
            c.valid, c.status = False, "at_bound"
        elif not supported:
            c.valid, c.status = False, "unsupported"
        elif low:
            c.valid, c.status = False, "negligible"
        elif _subordinate(c.member_delta_bic):
            c.valid, c.status = False, "subordinate"
        else:
            c.valid, c.status = True, "valid"
    for c in cands:
        if c.valid and c.effects and _negligible_rival(c, cands):
            c.valid, c.status = False, "negligible_rival"


def _negligible_rival(c: VCandidate, cands: list[VCandidate]) -> VCandidate | None:
    """A set that fits at least as well as ``c`` (within :data:`THRESHOLD`) with part of
    ``c``'s members and only negligible others: what ``c`` adds over that part, the record
    explains as well by adjustments that change nothing a user sees (a 0.7 ms delay tweak that
    beats a roll drag on a clean chirp flight), so ``c`` is not evidence of missing physics."""
    mine = c.key()
    for d in cands:
        if d.status != "negligible" or d.bic > c.bic + THRESHOLD:
            continue
        low = {lab for lab, v in d.relevance.items() if v < RELEVANCE_MIN}
        if d.key() - low < mine and not low & mine:
            return d
    return None


def _subordinate(support: dict) -> list:
    """Members whose support is below :data:`SHARE_MIN` of the strongest other member's."""
    if len(support) < 2:
        return []
    return [lab for lab, v in support.items()
            if v < SHARE_MIN * max(w for m, w in support.items() if m != lab)]


def _best(cands: list[VCandidate], nominal: VCandidate) -> VCandidate:
    valid = [c for c in cands if c.valid]
    return min(valid, key=lambda c: c.bic) if valid else nominal


def _folds(r: VehicleReplay) -> list[np.ndarray]:
    idx = np.arange(r.nw)
    return [idx % 2 == 0, idx % 2 == 1]


def _heldout(s: Search, c: VCandidate) -> np.ndarray:
    """Cross-fitted SSE per output of ``c``: each fold scored with parameters refitted on the
    other."""
    r = s.r
    sse = np.zeros(r.p)
    for test in _folds(r):
        train = ~test
        zs = c.z
        if c.entries:  # (the nominal's re-fitted quantities too)
            rt = subset(r, train)
            zs = s.refine([(c.entries, c.z)], iterations=2, r=rt)[0][0]
        rv = subset(r, test)
        R = s.residuals([(c.entries, zs)], rv)
        sse += rv.sse_outputs(R)[0]
    return sse


def _confirm(s: Search, best: VCandidate, cands, nominal, residual_of, by_label):
    """Held-out check of ``best``; drop members that do not generalise (repeat on the rest)."""
    dropped = []
    sse0 = _heldout(s, nominal)
    ll0 = s.loglik(sse0)
    gains: dict = {}
    by_key = {c.key(): c for c in cands.values()}
    sse_best = sse0
    while best.effects:
        sse_best = _heldout(s, best)
        ll_best = s.loglik(sse_best)
        bad = None
        gains = {}
        for e in best.effects:
            rest = by_key.get(best.key() - {e.label})
            ll_rest = ll0 if not rest or not rest.effects else s.loglik(_heldout(s, rest))
            gains[e.label] = ll_rest - ll_best
            if gains[e.label] < HELDOUT_MIN and bad is None:
                bad = e.label
        if bad is None:
            break
        dropped.append(bad)
        best = by_key.get(best.key() - {bad}, nominal)
        if not best.valid:
            best = nominal
    return {"sse_before": sse0, "sse_after": sse_best, "gain_chi2": gains}, best, dropped

