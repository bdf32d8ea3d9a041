"""``bench run`` and ``bench regress``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from bench import workspace
from bench.cases.scheduler import scheduler_options


def _console():
    from rich.console import Console

    return Console(stderr=True, highlight=False)


def print_result(result, console=None) -> None:
    """The human table of one case: spec, measured, limit, verdict (stderr)."""
    from rich.table import Table

    from bench.cases.specs import limit_text

    console = console or _console()
    t = Table(title=f"{result.case}  ({result.spec_row} specs, expect {result.expect})", title_justify="left")
    for col in ("spec", "measured", "limit", "verdict", "note"):
        t.add_column(col)
    for s in result.specs:
        v = "n/a" if s["value"] is None else f"{s['value']:.4g}"
        lim = limit_text(s)
        colour = "green" if s["verdict"] == "pass" else "red"
        t.add_row(s["metric"], v, lim, f"[{colour}]{s['verdict']}[/]", s.get("note", ""))
    console.print(t)
    for name, var in (result.variants or {}).items():
        ev = (var.get("events") or [{}])[0]
        st, ov = ev.get("settling_time_s"), ev.get("overshoot_pct")
        console.print(f"  variant {name}: settling {'n/a' if st is None else f'{st:.3g} s'}, "
                      f"overshoot {'n/a' if ov is None else f'{ov:.3g} %'}, "
                      f"NRMSE vs the case's plant {var['nrmse_vs_main']:.3g}, "
                      f"peak |response| {var['peak_abs_response']:.3g}")
    if result.stopped_by:
        console.print(f"  [yellow]run ended early at {result.sim_time_s:g} s: {result.stopped_by}[/]")
    verdict = "PASS" if result.ok else "FAIL"
    extra = f" (expected fail: {result.reason})" if result.expect == "fail" else ""
    console.print(f"[bold]{verdict}[/]: specs {result.verdict}{extra}; "
                  f"{result.sim_time_s:g} s simulated in {result.wall_s:.2f} s"
                  + (f"; log {result.record}" if result.record else ""))


@click.command("run")
@click.argument("case_file", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the result JSON on stdout.")
@click.option("--no-record", is_flag=True, help="Do not write the MCAP log.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Also write the result JSON here.")
@click.option("--check", "check_only", is_flag=True, help="Validate and build the case, do not run it.")
@click.option("--log-dir", type=click.Path(file_okay=False), help=workspace.LOG_DIR_HELP)
def run(case_file, as_json, no_record, output, check_only, log_dir):
    """Run CASE_FILE against its specs (exit 0 pass, 1 spec failure, 2 error)."""
    from bench.cases.runner import run_case
    from bench.cli import exit_with
    from bench.errors import ConfigError

    if not Path(case_file).exists():
        raise ConfigError(f"{case_file}: case file not found")
    if check_only:
        from bench.cases.runner import check_case

        master = check_case(case_file)
        click.echo(f"{case_file}: ok ({len(master.order)} blocks, {len(master.names)} signals)", err=True)
        return
    result = run_case(case_file, record=not no_record, progress=sys.stderr.isatty() and not as_json,
                      log_dir=log_dir)
    if output:
        result.write(output)
    if as_json:
        click.echo(json.dumps(result.as_dict(), indent=2))
    else:
        print_result(result)
    exit_with(result.exit_code)


@click.command("regress")
@click.argument("target", default="testcases", type=click.Path())
@click.option("--junit", type=click.Path(dir_okay=False), help="Write JUnit XML here.")
@click.option("--html", "html_out", type=click.Path(dir_okay=False),
              help="Write the HTML summary here (default: regression.html in the log folder).")
@click.option("--baseline", type=click.Path(dir_okay=False), help="Compare metrics with this baseline JSON.")
@click.option("--update-baseline", type=click.Path(dir_okay=False), help="Write the metrics as a baseline.")
@click.option("--workers", type=click.IntRange(1, 64), default=1, show_default=True,
              help="Local worker processes.")
@scheduler_options
@click.option("--timeout", "timeout_s", type=click.FloatRange(0, None, min_open=True),
              help="Wall-clock budget per case [s]: a case past it stops as an error.")
@click.option("-k", "keyword", metavar="EXPR",
              help="Only cases whose file path matches EXPR (words, and/or/not, as pytest -k).")
@click.option("-x", "--exitfirst", is_flag=True,
              help="Stop at the first case that does not meet its expectation.")
@click.option("--lf", "--last-failed", "last_failed", is_flag=True,
              help="Only the cases that did not meet their expectation last time (all if none).")
@click.option("--compare", is_flag=True, help="Print the paper's controller comparisons (Fig. 44-46).")
@click.option("--no-record", is_flag=True, help="Do not write MCAP logs.")
@click.option("--json", "as_json", is_flag=True, help="Print all results as JSON on stdout.")
@click.option("--log-dir", type=click.Path(file_okay=False), help=workspace.LOG_DIR_HELP)
def regress(target, junit, html_out, baseline, update_baseline, workers, scheduler, tls_ca, tls_cert,
            tls_key, timeout_s, keyword, exitfirst, last_failed, compare, no_record, as_json, log_dir):
    """Run every case under TARGET; exit 0 when each meets its expectation, 1 otherwise, 2 on error.

    Only case files count: other bench files under TARGET (controllers, model cards, vehicle
    files, systems) are skipped with one line each.  The cases that did not meet their
    expectation are remembered in the log folder's .bench_lastfailed.json for --last-failed.
    """
    from rich.table import Table

    from bench.cases import regression as rg
    from bench.cases.scheduler import from_options
    from bench.cases.specs import load_spec_table
    from bench.cli import exit_with
    from bench.errors import ConfigError, OutputError

    scheduler = from_options(scheduler, tls_ca, tls_cert, tls_key)
    if workers > 1 and scheduler is None:
        rg.start_local_workers()  # the workers' imports run while the cases are found
    selected = rg.keyword_filter(keyword) if keyword is not None else None
    console = _console()
    skipped: list = []
    paths = rg.find_cases(target, skipped=skipped)
    for f, kind in skipped:
        click.echo(f"skipped {f}: a {kind} file, not a case", err=True)
    record_file = rg.last_failed_file(log_dir)
    previous = rg.load_last_failed(record_file)
    if selected is not None:
        paths = [p for p in paths if selected(p)]
    if last_failed:
        again = [p for p in paths if str(p.resolve()) in previous]
        if again:
            paths = again
        else:
            console.print("no recorded failures among these cases: running them all")
    if not paths:
        raise ConfigError(f"{target}: no case matches -k {keyword!r}")
    rg.log_owners(paths, log_dir)  # refused before the first line of output (run_suite checks too)
    html_out = html_out or workspace.log_dir(log_dir) / "regression.html"
    console.print(f"running {len(paths)} cases "
                  + (f"on {scheduler.address}" if scheduler else f"with {workers} worker(s)"))

    def progress(done, total, r):
        """One line per finished case: count, ok/BAD/ERR, name, spec verdict, wall time [s]."""
        mark = "ok " if r.ok else ("ERR" if r.verdict == "error" else "BAD")
        console.print(f"[{done:>3}/{total}] {mark} {r.case:<28} specs {r.verdict:<5} {r.wall_s:6.1f} s"
                      + (f"  {r.error}" if r.error else ""))

    results = rg.run_suite(paths, workers=workers, scheduler=scheduler, record=not no_record,
                           progress=progress, timeout_s=timeout_s, exitfirst=exitfirst,
                           log_dir=log_dir)
    try:
        rg.save_last_failed(results, previous, record_file)
    except OutputError as exc:  # a read-only case folder: the run stands, only the record is lost
        click.echo(f"bench: warning: {exc}", err=True)
    if len(results) < len(paths):
        click.echo(f"stopped at the first case that did not meet its expectation (-x): "
                   f"{len(paths) - len(results)} case(s) not run", err=True)
    tolerances = load_spec_table(workspace.spec_table_file(target)).drift
    drifts = rg.compare_baseline(results, rg.load_baseline(baseline), tolerances) if baseline else []
    if update_baseline:
        Path(update_baseline).parent.mkdir(parents=True, exist_ok=True)
        Path(update_baseline).write_text(json.dumps(rg.baseline_of(results), indent=2, sort_keys=True) + "\n")
    if junit:
        Path(junit).parent.mkdir(parents=True, exist_ok=True)
        Path(junit).write_text(rg.junit_xml(results, drifts=drifts))
    if html_out:
        Path(html_out).parent.mkdir(parents=True, exist_ok=True)
        Path(html_out).write_text(rg.html_summary(results, drifts=drifts))
    t = Table(title="regression", title_justify="left")
    for col in ("case", "expect", "specs", "ok", "wall [s]"):
        t.add_column(col)
    for r in results:
        t.add_row(r.case, r.expect, r.verdict, "[green]yes[/]" if r.ok else "[red]NO[/]", f"{r.wall_s:.1f}")
    console.print(t)
    for d in drifts:
        console.print(f"[yellow]drift[/] {d.text()}")
    comparisons = rg.paper_comparisons(results) if compare else []
    for c in comparisons:
        verdict = {True: "agrees", False: "DISAGREES", None: "not measured"}[c.agrees]
        vals = ", ".join(f"{k} {v:.4g}" if isinstance(v, (int, float)) else f"{k} n/a"
                         for k, v in c.measured.items())
        console.print(f"paper: {c.claim}: simulation {verdict} ({vals}) {c.note}")
    n_ok = sum(r.ok for r in results)
    console.print(f"{n_ok}/{len(results)} cases met their expectation; {len(drifts)} drift(s)"
                  + (f"; {len(skipped)} non-case file(s) skipped" if skipped else ""))
    if as_json:
        click.echo(json.dumps({
            "results": [r.as_dict() for r in results],
            "drift": [d.__dict__ for d in drifts],
            "comparisons": [c.__dict__ for c in comparisons]}, indent=2))
    if any(r.verdict == "error" for r in results):
        exit_with(2)
    exit_with(0 if n_ok == len(results) and not drifts else 1)
