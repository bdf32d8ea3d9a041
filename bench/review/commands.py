"""``bench report FILE -o report.html``: the self-contained review page of one log."""

from __future__ import annotations

import click


@click.command("report")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="HTML file to write.")
def report(file, output):
    """Write a self-contained HTML report of FILE: spec table, plots, parameters, timing."""
    from bench.review.report import write_report

    out = write_report(file, output)
    click.echo(f"wrote {out}", err=True)
