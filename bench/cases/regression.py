"""The nightly regression: every case, in parallel, against its expectation and a baseline.

Usage::

    paths = find_cases("testcases/")
    results = run_suite(paths, workers=2)                  # or scheduler="tcp://host:8786"
    drifts = compare_baseline(results, load_baseline("baseline.json"), load_spec_table().drift)
    Path("junit.xml").write_text(junit_xml(results, drifts=drifts))

Cases run in local worker processes (``workers``) or on an existing Dask distributed cluster
(``scheduler``: its address).  Each case is independent (its own master, plant and seed), so the
suite parallelises perfectly; the cost that remains is process start-up and FMU loading.  Local
workers are forked from one fork server that has imported what a case needs
(:func:`local_context`), and the longest simulated cases start first, so that no worker is
left with a long case at the end while the other idles.

Outputs: JUnit XML (one ``testcase`` per case *and* per spec, the Jenkins JUnit layout), an HTML
summary, and a baseline JSON ``{case: {metric: value}}``.  A metric that moved by more than its
tolerance (``testcases/specs.yaml`` ``drift``) from the baseline is *drift*, reported even when the
spec still passes.
"""

from __future__ import annotations

import html
import json
import math
import os
import re
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from bench import workspace
from bench.cases.result import CaseResult
from bench.cases.specs import limit_text
from bench.errors import ConfigError, OutputError


def case_kind(path: Path) -> str:
    """``"case"``, or the bench file kind (``controller``, ``model``, ``system``, ``specs``,
    ``vehicle``) whose top-level keys cover the file's and a case's do not.

    A file that cannot be read or parsed, or matches no kind, counts as a case (so its error is
    reported, not skipped).
    """
    from bench.cases.schema import Case
    from bench.yamlio import load_yaml, other_kind

    try:
        data = load_yaml(path)
    except ConfigError:
        return "case"
    if not isinstance(data, dict) or {k for k in data if isinstance(k, str)} <= set(Case.model_fields):
        return "case"
    return other_kind(data, Case) or "case"


def find_cases(target: str | Path, *, skipped: list | None = None) -> list[Path]:
    """Case files under ``target`` (a folder, recursively skipping ``systems/``) or the file itself.

    Other bench files in the folder (controllers, model cards, systems, vehicle files, spec
    tables) are not cases: each is appended to ``skipped`` as ``(path, kind)`` and left out.
    """
    p = Path(target)
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise ConfigError(f"{p}: no such case file or folder")
    cases = []
    for f in sorted(p.rglob("*.yaml")):
        if "systems" in f.relative_to(p).parts:
            continue
        kind = "specs" if f.name == "specs.yaml" else case_kind(f)
        if kind != "case":
            if skipped is not None:
                skipped.append((f, kind))
            continue
        cases.append(f)
    if not cases:
        raise ConfigError(f"{p}: no case files (*.yaml) found")
    return cases


# -- selecting cases: -k EXPR, --last-failed ----------------------------------------------------
_TOKEN = re.compile(r"\s*(\(|\)|[^\s()]+)")


def keyword_filter(expr: str):
    """A predicate ``f(path) -> bool`` for ``-k EXPR`` (pytest's syntax): words match as
    case-insensitive substrings of the case file's path without ``.yaml``, combined with
    ``and``, ``or``, ``not`` and parentheses.  ``-k "roll and not lqr"``.

    Raises
    ------
    ConfigError
        An empty or malformed expression.
    """
    tokens = _TOKEN.findall(expr)
    if not tokens or "".join(tokens) != "".join(expr.split()):
        raise ConfigError(f"-k: expected words joined by and/or/not, got {expr[:80]!r}")
    pos = 0

    def peek():
        return tokens[pos] if pos < len(tokens) else None

    def take(expected=None):
        nonlocal pos
        tok = peek()
        if tok is None or (expected is not None and tok != expected):
            raise ConfigError(f"-k {expr[:80]!r}: expected {expected or 'a word'} at the end"
                              if tok is None else
                              f"-k {expr[:80]!r}: expected {expected or 'a word'}, got {tok!r}")
        pos += 1
        return tok

    def primary():
        tok = peek()
        if tok == "not":
            take()
            inner = primary()
            return lambda name: not inner(name)
        if tok == "(":
            take()
            inner = disjunction()
            take(")")
            return inner
        if tok in (")", "and", "or", None):
            take("a word")
        word = take().lower()
        return lambda name: word in name

    def joined(term, word, combine):
        """``term (word term)*``: ``combine`` (all / any) of the terms' verdicts."""
        terms = [term()]
        while peek() == word:
            take()
            terms.append(term())
        return lambda name: combine(t(name) for t in terms)

    def conjunction():
        return joined(primary, "and", all)

    def disjunction():
        return joined(conjunction, "or", any)

    pred = disjunction()
    if peek() is not None:
        take("and/or")
    return lambda path: pred(str(Path(path).with_suffix("")).lower())


def last_failed_file(log_dir: str | Path | None = None) -> Path:
    """Where ``bench regress`` remembers the cases that did not meet their expectation:
    ``.bench_lastfailed.json`` in the log folder (bench writes nowhere else; the record holds
    resolved case paths, so one log folder serves several case folders)."""
    return workspace.log_dir(log_dir) / ".bench_lastfailed.json"


def load_last_failed(path: Path) -> set[str]:
    """Resolved paths of the cases the previous run did not pass (empty: none recorded)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return set()
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: cannot read the last run's failures: {exc}") from None
    failed = data.get("failed") if isinstance(data, dict) else None
    if not isinstance(failed, list) or not all(isinstance(f, str) for f in failed):
        raise ConfigError(f"{path}: expected {{\"failed\": [case files]}}; delete it to start over")
    return set(failed)


def save_last_failed(results: list[CaseResult], previous: set[str], path: Path) -> None:
    """Record this run's failures: the previous set, minus the cases that now met their
    expectation, plus those that did not (cases not run keep their state)."""
    failed = set(previous)
    for r in results:
        key = str(Path(r.file).resolve())
        (failed.add if not r.ok else failed.discard)(key)
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps({"failed": sorted(failed)}, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, p)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{p}: cannot record the failed cases: {exc.strerror}") from None


def log_owners(paths: list[Path], log_dir: str | Path | None = None) -> dict[Path, Path]:
    """``{log file: case file}`` of the cases in ``paths``.

    Raises
    ------
    ConfigError
        Two cases would write the same log (one line naming both); a case that does not load is
        left to fail on its own when it runs.
    """
    from bench.cases.runner import record_path
    from bench.cases.schema import load_case
    from bench.errors import BenchError

    owners: dict[Path, Path] = {}
    for p in paths:
        try:
            case = load_case(p)
        except BenchError:
            continue
        log = record_path(case.model_copy(update={"record": case.record or True}), p, log_dir)
        if log in owners:
            raise ConfigError(f"{owners[log]} and {p} would both write {log}: rename one file or give "
                              "one of them its own record: name")
        owners[log] = p
    return owners


def case_id(case_file: str | Path) -> str:
    """A dotted name of the case *file* (``testcases.roll_lqg``): JUnit's classname, unique per file."""
    p = Path(case_file).resolve()
    try:
        p = p.relative_to(Path.cwd())
    except ValueError:
        pass
    return ".".join(p.with_suffix("").parts).lstrip(".")


def run_case_dict(path: str, record: bool = True, timeout_s: float | None = None,
                  log_dir: str | None = None) -> dict:
    """Worker entry point: run one case and return its result as a plain dict (picklable).

    Any error (a timeout included) becomes a result with verdict ``"error"`` so one broken case
    never stops the suite.  ``log_dir`` is absolute (a Dask worker runs in another folder).
    """
    from bench.cases.runner import run_case
    from bench.errors import BenchError

    t0 = time.perf_counter()
    try:
        return run_case(path, record=record, timeout_s=timeout_s, log_dir=log_dir).as_dict()
    except BenchError as exc:
        msg = str(exc)
    except Exception as exc:  # a crash in one case is reported, the suite goes on
        msg = f"{type(exc).__name__}: {exc}"
    return CaseResult(case=Path(path).stem, file=str(path), verdict="error", error=msg,
                      wall_s=time.perf_counter() - t0).as_dict()


def _trusted_call(trust, func, *args):
    """Run ``func(*args)`` under the client's :class:`~bench.blocks.trust.Trust` (the worker
    re-checks every plant the task names against it; its own environment adds nothing)."""
    from bench.blocks.trust import trusting

    with trusting(trust):
        return func(*args)


#: what a case imports on its first run, and what the ``bench`` script imports (a worker runs
#: its parent's main script again, as ``__mp_main__``): the local workers' fork server imports it
#: once
WORKER_PRELOAD = ("bench.cli", "bench.cases.runner", "bench.control.design", "bench.blocks.fmu",
                  "bench.recording.recorder",
                  # not imported by a run with its gains cached, but by the position cases' tilt
                  # model, model-card variants and any cache miss: once here, not per worker
                  "scipy.linalg")


def local_context():
    """The :mod:`multiprocessing` context local workers start in.

    A fork server where the platform has one (Linux, macOS): a fresh process that imports
    :data:`WORKER_PRELOAD` and does nothing else (no FMU loaded, no thread started) forks each
    worker, so a worker starts with bench imported instead of importing it again (~0.5 CPU s
    per spawned worker, paid by each before its first case).  Elsewhere spawn.  Never a fork of
    this process: it may hold loaded FMUs and threads.
    """
    import multiprocessing

    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(list(WORKER_PRELOAD))
    return ctx


def start_local_workers() -> None:
    """Start the fork server of :func:`local_context` now, so that its imports run while this
    process is still finding and checking the cases (``bench regress --workers N``)."""
    if local_context().get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


def _take_environment(environ: dict) -> None:
    """A local worker's initializer: this process's environment at the pool's start (a worker
    forked from the fork server would otherwise have the server's, from its own start)."""
    os.environ.clear()
    os.environ.update(environ)


def parallel_map(func, items: list, *, workers: int = 1, scheduler: str | None = None,
                 progress=None, stop=None, order: list[int] | None = None) -> list:
    """``[func(*item) for item in items]`` on local processes or a Dask cluster, in input order.

    Every task carries the trust in force here (:func:`bench.blocks.trust.current`): a worker
    imports exactly the plant code this process would.

    Parameters
    ----------
    func : callable
        A module-level function (picklable) returning a picklable value.
    items : list of tuple
        Argument tuples.
    workers : int
        Local worker processes (1 = in this process, serially).
    scheduler : str or bench.cases.scheduler.Scheduler, optional
        A running Dask scheduler (``tcp://127.0.0.1:8786``, or a :class:`Scheduler` with TLS
        files); overrides ``workers``.  An empty or malformed address is an error.
    progress : callable(done, total, index, value), optional
        Called as each item finishes.
    stop : callable(value) -> bool, optional
        When it returns True for a finished item, the items not yet finished are cancelled and
        come back as ``None`` (``bench regress -x``).
    order : list of int, optional
        The order in which workers (local or Dask) start the items, e.g. longest first (default:
        input order).  Serially the items run in input order.
    """
    from bench.blocks.trust import current

    trust = current()
    out: dict[int, object] = {}

    def done(i, value):
        out[i] = value
        if progress:
            progress(len(out), len(items), i, value)

    first = list(range(len(items))) if order is None else list(order)
    if scheduler is not None:
        from distributed import as_completed

        from bench.cases.scheduler import Scheduler
        from bench.cases.scheduler import scheduler as parse_scheduler

        sched = scheduler if isinstance(scheduler, Scheduler) else parse_scheduler(scheduler)
        client = sched.client()
        try:
            futs = {client.submit(_trusted_call, trust, func, *items[i], pure=False): i
                    for i in first}
            for fut in as_completed(futs):
                done(futs[fut], fut.result())
                if stop is not None and stop(out[futs[fut]]):
                    client.cancel([f for f in futs if futs[f] not in out])
                    break
        finally:
            client.close()
    elif workers > 1 and len(items) > 1:
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures import as_completed as done_iter

        with ProcessPoolExecutor(max_workers=workers, mp_context=local_context(),
                                 initializer=_take_environment, initargs=(dict(os.environ),)) as pool:
            futs = {pool.submit(_trusted_call, trust, func, *items[i]): i for i in first}
            for fut in done_iter(futs):
                done(futs[fut], fut.result())
                if stop is not None and stop(out[futs[fut]]):
                    pool.shutdown(wait=True, cancel_futures=True)
                    break
    else:
        for i, args in enumerate(items):
            done(i, func(*args))
            if stop is not None and stop(out[i]):
                break
    return [out.get(i) for i in range(len(items))]


def run_suite(paths: list[Path], *, workers: int = 1, scheduler=None, record: bool = True,
              progress=None, timeout_s: float | None = None, exitfirst: bool = False,
              log_dir: str | Path | None = None) -> list[CaseResult]:
    """Run every case in ``paths`` (see :func:`parallel_map`); results in the order of ``paths``.

    ``progress(done, total, result)`` is called as each case finishes.  ``timeout_s`` is each
    case's wall-clock budget (:func:`bench.cases.runner.run_case`); with ``exitfirst`` the suite
    stops at the first case that does not meet its expectation and the cases not finished are
    left out of the results.  Two cases that would write the same log are refused (ConfigError)
    before any runs.
    """
    log_owners(paths, log_dir)
    folder = str(workspace.log_dir(log_dir))
    cb = (lambda d, n, i, v: progress(d, n, CaseResult.from_dict(v))) if progress else None
    longest_first = sorted(range(len(paths)), key=lambda i: -simulated_s(paths[i]))
    res = parallel_map(run_case_dict, [(str(Path(p).resolve()), record, timeout_s, folder) for p in paths],
                       workers=workers, scheduler=scheduler, progress=cb,
                       stop=(lambda v: not v["ok"]) if exitfirst else None, order=longest_first)
    return [CaseResult.from_dict(r) for r in res if r is not None]


def simulated_s(path: str | Path) -> float:
    """A case file's ``duration_s`` [s] (how long its run takes, roughly); 0 when it does not
    read as a case (its run reports why)."""
    from bench.yamlio import load_yaml

    try:
        data = load_yaml(path)
        t = float(data.get("duration_s", 0.0)) if isinstance(data, dict) else 0.0
    except (ConfigError, TypeError, ValueError):
        return 0.0
    return t if math.isfinite(t) else 0.0


# -- baseline and drift ------------------------------------------------------------------------
def baseline_of(results: list[CaseResult]) -> dict[str, dict[str, float]]:
    """``{case: {metric: value}}`` of every finite measured metric (``specs.METRICS``) per case."""
    from bench.cases.specs import METRICS

    base = {}
    for r in results:
        if r.verdict == "error":
            continue
        base[r.case] = {k: v for k, v in r.metrics.items() if k in METRICS
                        and isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)}
    return base


@dataclass
class Drift:
    """A metric of a case that moved from its baseline value beyond its tolerance (``value``
    ``None``: no longer measured)."""

    case: str
    metric: str
    baseline: float
    value: float | None
    tolerance: str

    def text(self) -> str:
        """One line for the report."""
        v = "missing" if self.value is None else f"{self.value:.6g}"
        return (f"{self.case}: {self.metric} moved from {self.baseline:.6g} to {v} "
                f"(tolerance {self.tolerance})")


def compare_baseline(results: list[CaseResult], baseline: dict, tolerances: dict) -> list[Drift]:
    """Every metric that moved beyond its tolerance (metrics without a tolerance must match to 1e-9)."""
    from bench.cases.specs import Tolerance

    drifts = []
    for r in results:
        if r.case not in baseline or r.verdict == "error":
            continue
        for metric, b in baseline[r.case].items():
            tol = tolerances.get(metric) or Tolerance(abs=1e-9)
            v = r.metrics.get(metric)
            if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
                drifts.append(Drift(r.case, metric, b, None, _tol_text(tol)))
            elif not tol.allows(b, v):
                drifts.append(Drift(r.case, metric, b, float(v), _tol_text(tol)))
    return drifts


def _tol_text(tol) -> str:
    parts = []
    if tol.abs:
        parts.append(f"±{tol.abs:g}")
    if tol.rel:
        parts.append(f"±{100 * tol.rel:g} %")
    return " or ".join(parts) or "exact"


def load_baseline(path: str | Path) -> dict:
    """The baseline JSON ``{case: {metric: value}}`` (:func:`baseline_of` of an earlier run).

    Raises
    ------
    ConfigError
        A missing file, invalid JSON (with its line) or another shape.
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{p}: baseline file not found") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{p}:{exc.lineno}: not valid JSON: {exc.msg}") from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ConfigError(f"{p}: expected a JSON object {{case: {{metric: value}}}}")
    return data


# -- reports -----------------------------------------------------------------------------------
def junit_xml(results: list[CaseResult], *, drifts: list[Drift] = ()) -> str:
    """JUnit XML in the Jenkins layout: one testsuite, a testcase per case and one per spec."""
    cases = []
    failures = errors = 0
    drift_by_case: dict[str, list[Drift]] = {}
    for d in drifts:
        drift_by_case.setdefault(d.case, []).append(d)
    for r in results:
        cls = case_id(r.file) if r.file else f"bench.{r.case}"
        tc = ET.Element("testcase", classname=cls, name="expectation", time=f"{r.wall_s:.3f}")
        if r.verdict == "error":
            ET.SubElement(tc, "error", message=(r.error or "error")[:500], type="error").text = r.error
            errors += 1
        elif not r.ok:
            msg = (f"expected {r.expect}, specs {r.verdict}" +
                   (f" ({r.reason})" if r.reason else ""))
            ET.SubElement(tc, "failure", message=msg, type="expectation").text = msg
            failures += 1
        if r.case in drift_by_case:
            ET.SubElement(tc, "system-out").text = "\n".join(d.text() for d in drift_by_case[r.case])
        cases.append(tc)
        for s in r.specs:
            st = ET.Element("testcase", classname=cls, name=s["name"], time="0")
            if s["verdict"] != "pass":
                v = "n/a" if s["value"] is None else f"{s['value']:.4g}"
                msg = (f"{s['metric']} = {v}, limit {limit_text(s)}"
                       + (" (expected to fail)" if r.expect == "fail" else ""))
                if r.expect == "fail":
                    ET.SubElement(st, "skipped", message=msg)
                else:
                    ET.SubElement(st, "failure", message=msg, type="spec").text = msg
                    failures += 1
            cases.append(st)
    total_time = sum(r.wall_s for r in results)
    suite = ET.Element("testsuite", name="bench.regression", tests=str(len(cases)),
                       failures=str(failures), errors=str(errors),
                       skipped=str(sum(1 for c in cases if c.find("skipped") is not None)),
                       time=f"{total_time:.3f}",
                       timestamp=time.strftime("%Y-%m-%dT%H:%M:%S"), hostname="localhost")
    suite.extend(cases)
    root = ET.Element("testsuites", name="bench", tests=suite.get("tests"), failures=str(failures),
                      errors=str(errors), time=f"{total_time:.3f}")
    root.append(suite)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def html_summary(results: list[CaseResult], *, drifts: list[Drift] = (),
                 title: str = "bench regression") -> str:
    """A self-contained HTML page: one row per case, its specs, drift, and links to logs."""
    esc = html.escape
    rows = []
    for r in results:
        colour = "#d4edda" if r.ok else ("#f8d7da" if r.verdict != "error" else "#fff3cd")
        specs = "<br>".join(
            f"{esc(s['metric'])}: {'n/a' if s['value'] is None else format(s['value'], '.4g')} "
            f"({esc(limit_text(s))}) <b>{esc(s['verdict'])}</b>" for s in r.specs)
        rows.append(
            f"<tr style='background:{colour}'><td>{esc(r.case)}</td><td>{esc(r.expect)}</td>"
            f"<td>{esc(r.verdict)}</td><td>{'yes' if r.ok else 'NO'}</td>"
            f"<td>{specs or esc(r.error or '')}</td>"
            f"<td>{esc(r.reason or '')}</td><td>{r.wall_s:.1f}</td>"
            f"<td>{esc(r.record or '')}</td></tr>")
    drift_html = "".join(f"<li>{esc(d.text())}</li>" for d in drifts) or "<li>none</li>"
    n_ok = sum(r.ok for r in results)
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>{esc(title)}</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}
td,th{{border:1px solid #999;padding:4px 8px;vertical-align:top;font-size:13px}}</style></head><body>
<h1>{esc(title)}</h1><p>{n_ok} of {len(results)} cases met their expectation.</p>
<table><tr><th>case</th><th>expect</th><th>specs</th><th>ok</th><th>measured (limit) verdict</th>
<th>reason</th><th>wall [s]</th><th>log</th></tr>{''.join(rows)}</table>
<h2>Drift from baseline</h2><ul>{drift_html}</ul></body></html>
"""


# -- the paper's comparisons (Fig. 44-46) ------------------------------------------------------
@dataclass
class Comparison:
    """One claim of the paper, what the runs measured, and whether they agree (``None``: the
    runs needed were not in the suite)."""

    claim: str
    measured: dict = field(default_factory=dict)
    agrees: bool | None = None
    note: str = ""


def paper_comparisons(results: list[CaseResult]) -> list[Comparison]:
    """The paper's claims checked on the runs, reported as measured (never tuned)."""
    by = {r.case: r for r in results if r.verdict != "error"}
    out = []
    roll = {c: by[f"roll_{c}"].metrics for c in ("pid", "leadlag", "lqr", "lqg") if f"roll_{c}" in by}
    if "lqg" in roll and len(roll) > 1:
        for metric, claim in (("overshoot_pct", "LQG has the smallest roll overshoot (Fig. 44)"),
                              ("effort_variation", "LQG has the smoothest roll effort (Fig. 44)")):
            vals = {c: m.get(metric) for c, m in roll.items() if m.get(metric) is not None}
            best = min(vals, key=vals.get) if vals else None
            out.append(Comparison(claim, vals, best == "lqg" if best else None,
                                  f"smallest: {best}" if best else "not measured"))
    alt = {c: by[f"altitude_{c}"].metrics for c in ("leadlag", "lqg") if f"altitude_{c}" in by}
    if len(alt) == 2:
        for metric, claim in (("effort_variation", "LQG altitude effort is smoother than lead-lag (Fig. 46)"),
                              ("control_effort", "LQG altitude stays further from saturation (Fig. 46)")):
            a, b = alt["lqg"].get(metric), alt["leadlag"].get(metric)
            agrees = None if a is None or b is None else a < b
            out.append(Comparison(claim, {"lqg": a, "leadlag": b}, agrees))
        a, b = alt["lqg"].get("settling_time_s"), alt["leadlag"].get("settling_time_s")
        if a is not None and b is not None:
            out.append(Comparison("similar altitude settling time (Fig. 46)", {"lqg": a, "leadlag": b},
                                  abs(a - b) <= 0.5 * max(a, b), "within 50 % of each other"))
    return out
