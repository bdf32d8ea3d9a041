"""Run one test case: build, simulate, measure every step event, check the specs, record.

Usage::

    result = run_case("cases/roll_lqg.yaml")          # what ``bench run`` calls
    master = check_case("cases/roll_lqg.yaml")        # ``bench run --check``: built, not run

The regression calls :func:`run_case` in worker processes.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

import bench
from bench.blocks.trust import current, trusting
from bench.cases.build import build_case
from bench.cases.metrics import DEFINITION_VERSION, step_metrics
from bench.cases.result import CaseResult
from bench.cases.schema import Case, load_case, resolve
from bench.cases.specs import SpecRow, check, load_spec_table
from bench.cosim.master import Master, Observer
from bench.errors import ConfigError, SimulationError, nearest
from bench.workspace import git_revision, log_file, spec_table_file


def spec_row(case: Case, case_file) -> tuple[str, SpecRow]:
    """The spec row a case refers to (a name in the spec table, see
    :func:`bench.workspace.spec_table_file`) or its inline row."""
    if isinstance(case.specs, SpecRow):
        return "inline", case.specs
    table_file = spec_table_file(case_file)
    table = load_spec_table(table_file)
    if case.specs not in table.rows:
        raise ConfigError(f"{case_file}: specs: no row {case.specs!r} in the spec table {table_file}"
                          f"{nearest(case.specs, table.rows)}; rows: {', '.join(table.rows)}")
    return case.specs, table.rows[case.specs]


class Progress(Observer):
    """A rich progress bar on stderr, updated every 1 % of the run."""

    def __init__(self, label: str, stop_time: float):
        self.label, self.stop_time = label, stop_time

    def start(self, master):
        from rich.console import Console
        from rich.progress import BarColumn, TextColumn, TimeRemainingColumn
        from rich.progress import Progress as RichProgress

        self.every = max(1, round(self.stop_time / master.h / 100))
        self.bar = RichProgress(TextColumn("{task.description}"), BarColumn(),
                                TextColumn("{task.completed:.1f}/{task.total:.1f} s sim"),
                                TimeRemainingColumn(), console=Console(stderr=True), transient=True)
        self.bar.start()
        self.task = self.bar.add_task(self.label, total=self.stop_time)

    def tick(self, k, t, Y):
        if k % self.every == 0:
            self.bar.update(self.task, completed=t)

    def finish(self, result):
        self.bar.stop()


def _log_name(case: Case) -> str | None:
    """The log name ``record:`` gives (``None``: the case file's stem)."""
    return case.record.removesuffix(".mcap") if isinstance(case.record, str) else None


def record_path(case: Case, case_file, log_dir=None) -> Path | None:
    """The case's MCAP log: ``<log folder>/<case file stem>.mcap`` or the name ``record:`` gives."""
    if case.record is False:
        return None
    return log_file(case_file, ".mcap", name=_log_name(case), folder=log_dir)


def check_case(case_file: str | Path) -> Master:
    """Load, validate and build a case without running it (``bench run --check``).

    Plant code is never run: a Python plant's class is checked (and only a trusted module
    imported) but not instantiated (:meth:`bench.blocks.trust.Trust.checking_only`).
    """
    with trusting(current().checking_only()):
        case = load_case(case_file)
        spec_row(case, case_file)
        return Master(build_case(case, case_file).system)


class CaseTimeout(SimulationError):
    """A case ran longer than its wall-clock budget (``bench regress --timeout``)."""


class Deadline(Observer):
    """Stops a run (:class:`CaseTimeout`) once the wall clock passes ``deadline``
    (``time.monotonic()`` seconds); checked every 256 ticks, so it costs nothing per tick."""

    def __init__(self, deadline: float, timeout_s: float):
        self.deadline, self.timeout_s = deadline, timeout_s

    def check(self, where: str = "") -> None:
        """Raise :class:`CaseTimeout` (``where`` appended to its message) once past the deadline."""
        if time.monotonic() > self.deadline:
            raise CaseTimeout(f"timed out: longer than the {self.timeout_s:g} s per case "
                              f"(--timeout){where}")

    def tick(self, k, t, Y):
        if not k & 255:
            self.check(f", at t = {t:g} s of the simulation")


def run_case(case_file: str | Path, *, record: bool = True, progress: bool = False,
             write_json: bool = True, plant_override=None, observers=(), pacer=None,
             case: Case | None = None, timeout_s: float | None = None, log_dir=None) -> CaseResult:
    """Run the case in ``case_file`` and return its :class:`CaseResult`.

    A previous run's result file is removed before this run starts, and the new one is written
    atomically when the run is complete, so a failed run (an error, a full disk: the recorder's
    :class:`~bench.recording.mcapfile.RecordingError`) never leaves a result beside its log.

    Parameters
    ----------
    record : bool
        Write the MCAP log (``record:`` of the case; default ``<log folder>/<case file stem>.mcap``).
    progress : bool
        Show a progress bar on stderr.
    write_json : bool
        Write the result beside the log (``<log folder>/<stem>.json``).
    plant_override : Block, optional
        Fly this block instead of the case's plant (HIL bridge).
    pacer : callable, optional
        Real-time pacing (HIL), see :meth:`bench.cosim.master.Master.run`.
    case : Case, optional
        An already loaded (possibly modified, e.g. by a sweep) case; paths stay relative to
        ``case_file``.
    timeout_s : float, optional
        Wall-clock budget [s] from the call (building included); past it the run stops with
        :class:`CaseTimeout`.
    log_dir : path, optional
        The log folder (default: :func:`bench.workspace.log_dir`).

    Raises
    ------
    CaseTimeout
        The run took longer than ``timeout_s``.
    """
    deadline = Deadline(time.monotonic() + timeout_s, timeout_s) if timeout_s else None
    case = case if case is not None else load_case(case_file)
    row_name, row = spec_row(case, case_file)
    built = build_case(case, case_file, plant_override=plant_override)
    master = Master(built.system)
    obs = list(observers)
    if deadline is not None:
        deadline.check(", before the simulation started")
        obs.append(deadline)
    json_path = log_file(case_file, ".json", name=_log_name(case), folder=log_dir) if write_json else None
    if json_path is not None:
        json_path.unlink(missing_ok=True)  # never beside this run's log if this run fails
    rec = None
    rec_path = record_path(case, case_file, log_dir) if record else None
    if rec_path is not None:
        rec = _recorder(rec_path, case, case_file, built, master)
        if rec is not None:
            obs.append(rec)
    if progress:
        obs.append(Progress(case.name, case.duration_s))
    if rec is not None:
        _record_plan(rec, case, built)
    t_wall = time.perf_counter()
    try:
        res = master.run(case.duration_s, observers=obs, pacer=pacer)
        result = evaluate(case, case_file, built, res, row_name, row)
        result.wall_s = time.perf_counter() - t_wall
        if case.variants:
            result.variants = _run_variants(case, case_file, res, built, row,
                                            observers=[deadline] if deadline else [])
        if rec is not None:
            rec.metrics(result.as_dict())
            result.record = str(rec_path)
    finally:
        if rec is not None:
            rec.close()
    if json_path is not None:
        result.write(json_path)
    return result


def _recorder(path: Path, case: Case, case_file, built, master):
    try:
        from bench.recording.recorder import Recorder
    except ImportError:  # recording lands separately; a run without it still checks its specs
        print(f"bench: warning: recording unavailable, {path} not written", file=sys.stderr)
        return None
    path.parent.mkdir(parents=True, exist_ok=True)
    attachments = {f"case/{Path(case_file).name}": Path(case_file)}
    for ctrl_file in [case.controller, *case.inner.values()]:
        ctrl = resolve(ctrl_file, case_file)
        if ctrl.exists():
            attachments[f"controller/{ctrl.name}"] = ctrl
    metadata = {
        "case": case.name, "case_file": str(case_file), "bench_version": bench.__version__,
        "git_revision": git_revision(Path(case_file).resolve().parent) or "unknown",
        "seed": str(case.sensors.seed),
        "parameters": built.vehicle.model_dump_json(), "step_s": repr(case.step_s),
        "metric_definition_version": DEFINITION_VERSION,
    }
    archive = getattr(built.system.blocks.get("plant"), "archive", None)
    if archive is not None:  # an FMU plant: its GUID and model description go with the log
        metadata["fmu_guid"] = str(archive.md.guid)
        metadata["fmu_path"] = str(archive.path)
        attachments["fmu/modelDescription.xml"] = archive.directory / "modelDescription.xml"
    return Recorder(path, metadata=metadata, attachments=attachments)


def _record_plan(rec, case: Case, built) -> None:
    """The case start, its step events, faults and disturbances on /bench/events, posted before
    the run: the recorder writes each with the chunk that reaches its time, so a log cut short
    (a killed run) still holds the events that happened and reviews."""
    rec.event(0.0, "case_start", case=case.name, duration_s=case.duration_s)
    for ev in built.events:
        signal = built.measured["ref" if ev.signal == "ref" else ev.signal][0]
        rec.event(ev.t0, "step", signal=signal, r0=ev.r0, r1=ev.r1)
    for f in case.faults:
        rec.event(f.time_s, "fault", motor=f.motor, efficiency=f.efficiency)
    for d in case.disturbances:
        rec.event(d.time_s, "disturbance_on", force_n=list(d.force_n), torque_nm=list(d.torque_nm))
        rec.event(d.time_s + d.duration_s, "disturbance_off")


def event_metrics(built, res, row: SpecRow) -> list[dict]:
    """:class:`StepMetrics` dicts (with ``signal``) of every step event inside the run ``res``."""
    events = []
    for ev in built.events:
        if ev.t0 >= res.stop_time:  # the run ended early (an FMU asked to stop): nothing to measure
            continue
        y_addr, u_addr, u_ref = built.measured["ref" if ev.signal == "ref" else ev.signal]
        m = step_metrics(res.time, res[y_addr], t0=ev.t0, r0=ev.r0, r1=ev.r1, t_end=ev.t_end,
                         u=res[u_addr], u_ref=u_ref, u_limit=row.command_limit,
                         abs_tol=row.settling_abs_tol)
        events.append({**m.as_dict(), "signal": y_addr})
    return events


def evaluate(case: Case, case_file, built, res, row_name: str, row: SpecRow) -> CaseResult:
    """Metrics of every step event, spec verdicts of the first one, expectation."""
    events = event_metrics(built, res, row)
    specs = []
    metrics = {}
    if events:
        metrics = {k: v for k, v in events[0].items() if k not in ("signal",)}
        specs = [s.as_dict() for s in check(row, metrics, row_name=row_name)]
    else:  # a chirp, or a run that stopped before its step: say so instead of passing silently
        specs = [{"name": f"{row_name}.step_event", "metric": "step_event", "value": None, "min": None,
                  "max": None, "verdict": "fail",
                  "note": "no step event inside the run to measure the specs on"}]
    verdict = "pass" if specs and all(s["verdict"] == "pass" for s in specs) else "fail"
    if res.stopped_by:
        verdict = "fail"
    ok = verdict == case.expect
    return CaseResult(case=case.name, file=str(case_file), verdict=verdict, expect=case.expect,
                      reason=case.reason, ok=ok, specs=specs, events=events, metrics=metrics,
                      spec_row=row_name, sim_time_s=res.stop_time,
                      definition_version=DEFINITION_VERSION, bench_version=bench.__version__,
                      stopped_by=res.stopped_by)


def _run_variants(case: Case, case_file, main_res, built, row: SpecRow, observers=()) -> dict:
    """Fly each variant and report its metrics and how far its response is from the main run."""
    out = {}
    y_addr = next(iter(built.measured.values()))[0]
    y_main = main_res[y_addr]
    for var in case.variants:
        vb = build_case(case, case_file, plant_spec=var.plant or case.plant, delay_override=var.delay_s)
        vr = Master(vb.system).run(case.duration_s, observers=observers)
        y = vr[y_addr]
        diverged = not np.all(np.isfinite(y))
        denom = float(np.linalg.norm(y_main - y_main.mean()))
        nrmse = math.inf if diverged else float(np.linalg.norm(y - y_main)) / denom if denom else math.nan
        out[var.name] = {"nrmse_vs_main": nrmse, "peak_abs_response": float(np.max(np.abs(y))),
                         "events": event_metrics(vb, vr, row)}
    return out
