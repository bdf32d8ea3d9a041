"""``bench plant``: quadrotor plant tools.

- ``bench plant linearize (python|fmu|FILE.fmu) [--params FILE] [--set NAME=VALUE ...] [--json]
  [-o PATH]``: numerical linearisation around hover (eq. 12-13), per axis the transfer-function
  gain and poles next to eq. (28)-(31).

Heavy imports happen inside the commands so ``bench --help`` stays fast.
"""

from __future__ import annotations

import json

import click


def _parse_sets(items: tuple[str, ...]) -> dict[str, float]:
    from bench.errors import ConfigError

    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ConfigError(f"--set: expected NAME=VALUE, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ConfigError(f"--set {name}: expected a number, got {value!r}") from None
    return out


@click.group()
def plant():
    """Quadrotor plant tools (linearize)."""


@plant.command("linearize")
@click.argument("target", default="python")
@click.option("--params", "params", type=click.Path(dir_okay=False), default=None,
              help="Vehicle parameter file (default: the paper's, fmus/quadrotor/params.yaml).")
@click.option("--set", "sets", multiple=True, metavar="NAME=VALUE",
              help="Override a vehicle parameter, e.g. --set mass_kg=2.0 (repeatable).")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON on stdout.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="Also write the JSON result to this file.")
def linearize_cmd(target, params, sets, as_json, output):
    """Linearise TARGET around hover: 'python' (the Python plant), 'fmu' (fmus/quadrotor.fmu,
    built if missing or stale) or a quadrotor .fmu file (FMI 2 or 3)."""
    from bench.plants.linearize import format_table, linearize

    lin = linearize(target, params=params, overrides=_parse_sets(sets) or None)
    data = lin.to_dict()
    if output:
        with open(output, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2)
    if as_json:
        click.echo(json.dumps(data))
    else:
        click.echo(format_table(lin), err=True)
