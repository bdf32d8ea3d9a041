"""``bench sweep``: Monte Carlo over dispersed plant parameters and delays."""

from __future__ import annotations

import json

import click

from bench.cases.scheduler import scheduler_options


@click.command("sweep")
@click.argument("case_file", type=click.Path(exists=True, dir_okay=False))
@click.option("--samples", type=click.IntRange(1, 1_000_000), default=100, show_default=True)
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True, help="Base seed of the sweep.")
@click.option("--workers", type=click.IntRange(1, 64), default=1, show_default=True)
@scheduler_options
@click.option("--disperse", multiple=True, metavar="NAME=SPEC",
              help="e.g. ixx_kg_m2=uniform_rel:0.3, delay_s=uniform:0.04:0.1 (repeatable).")
@click.option("--worst", type=click.IntRange(0), default=5, show_default=True, help="Worst cases to list.")
@click.option("--min-pass-probability", "min_p", type=click.FloatRange(0.0, 1.0), default=1.0,
              show_default=True, help="Exit 1 when the fraction of samples passing the specs is "
                                      "below this (default: any failing sample fails the sweep).")
@click.option("--replay", "replay_seed", type=int, help="Re-run the one sample with this seed "
                                                         "(exit code as bench run).")
@click.option("--json", "as_json", is_flag=True)
def sweep(case_file, samples, seed, workers, scheduler, tls_ca, tls_cert, tls_key, disperse, worst,
          min_p, replay_seed, as_json):
    """Fly CASE_FILE SAMPLES times with dispersed parameters; report the spec pass probability.

    Exit 0 when the pass fraction is at least --min-pass-probability, 1 below it, 2 on error.
    """
    from rich.console import Console

    from bench.cases import sweep as sw
    from bench.cases.scheduler import from_options
    from bench.cli import exit_with

    scheduler = from_options(scheduler, tls_ca, tls_cert, tls_key)
    console = Console(stderr=True, highlight=False)
    extra = dict(sw.parse_dispersion(d) for d in disperse)
    if replay_seed is not None:
        from bench.cases.commands import print_result

        result, values = sw.replay(case_file, replay_seed, extra=extra)
        console.print("sample parameters: " + ", ".join(f"{k}={v:.6g}" for k, v in values.items()))
        if as_json:
            click.echo(json.dumps({"parameters": values, "result": result.as_dict()}, indent=2))
        else:
            print_result(result, console)
        exit_with(result.exit_code)

    def progress(done, total, i, row):
        if done % max(1, total // 20) == 0 or done == total:
            console.print(f"  {done}/{total} samples")

    res = sw.sweep(case_file, samples=samples, seed=seed, workers=workers, scheduler=scheduler,
                   extra=extra, worst=worst, progress=progress)
    lo, hi = res.interval
    console.print(f"{res.case}: {res.passed}/{res.samples} samples pass the specs: "
                  f"p = {res.probability:.3f} (Wilson 95 % [{lo:.3f}, {hi:.3f}]); "
                  f"{res.samples / res.wall_s:.2f} samples/s")
    for r in res.worst:
        params = ", ".join(f"{k}={v:.4g}" for k, v in r["parameters"].items())
        console.print(f"  worst: seed {r['seed']} {r['verdict']} margin {r['margin']:.3g}  {params}"
                      f"  (re-run: bench sweep {case_file} --replay {r['seed']})")
    verdict = "PASS" if res.probability >= min_p else "FAIL"
    console.print(f"[bold]{verdict}[/]: pass fraction {res.probability:.3f} "
                  f"{'>=' if verdict == 'PASS' else '<'} --min-pass-probability {min_p:g}")
    if as_json:
        click.echo(json.dumps({**res.as_dict(), "min_pass_probability": min_p,
                               "verdict": verdict.lower()}, indent=2, default=float))
    exit_with(0 if verdict == "PASS" else 1)
