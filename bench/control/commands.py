"""``bench design``: design one controller file, or reproduce the paper's pole tables.

    bench design controllers/roll_lqg.yaml [--json] [--delay 0.06] [-o FILE]
    bench design --paper-tables [--json] [-o FILE]

``--paper-tables`` exits 0 when it ran (rows that do not reproduce are findings, shown per row),
2 on an error.  JSON goes to stdout (or ``-o``), the human table to stderr.
"""

from __future__ import annotations

import json

import click


def _emit(obj, as_json: bool, human: str, output: str | None) -> None:
    from bench.errors import ConfigError

    text = json.dumps(obj, indent=2)
    if output:
        try:
            with open(output, "w", encoding="utf-8") as f:
                f.write(text + "\n")
        except OSError as exc:
            raise ConfigError(f"-o {output}: cannot write: {exc.strerror}") from None
    if as_json:
        click.echo(text)
    click.echo(human, err=True)


@click.command("design")
@click.argument("controller", required=False, type=click.Path(dir_okay=False))
@click.option("--paper-tables", is_flag=True, help="Recompute Tables 3, 4, 8, 9, 10 (nine rows).")
@click.option("--delay", "delay_s", type=float, default=None,
              help="Also analyse with this transport delay [s] (2nd-order Padé).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON on stdout (nothing else there).")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Write the JSON here.")
def design(controller, paper_tables, delay_s, as_json, output):
    """Design a controller file (gains, poles, margins), or reproduce the paper's tables."""
    from bench.errors import ConfigError

    if paper_tables:
        if controller:
            raise ConfigError("give either CONTROLLER.yaml or --paper-tables, not both")
        from bench.control.paper_tables import format_table
        from bench.control.paper_tables import paper_tables as tables

        rows = tables()
        _emit([r.as_dict() for r in rows], as_json, format_table(rows), output)
        return
    if not controller:
        raise ConfigError("expected CONTROLLER.yaml or --paper-tables")
    if delay_s is not None and delay_s < 0:
        raise ConfigError(f"--delay: expected a delay >= 0 s, got {delay_s:g}")
    from bench.control.loader import read_controller, synthesize
    from bench.control.report import design_report, format_report

    cfg, data = read_controller(controller)
    rep = design_report(synthesize(cfg, where_data=data), delay_s)
    _emit(rep, as_json, format_report(rep), output)
