"""``bench fmu``: inspect, run and build FMUs.

- ``bench fmu info FILE.fmu [--json]``: FMI version, capabilities and variables;
- ``bench fmu run FILE.fmu --step-size H --stop-time T [--start NAME=VALUE ...] -o out.csv``:
  one FMU on the bench's own master, CSV in the layout of the Reference FMUs' ``<Model>_out.csv``;
- ``bench fmu build DIR [--fmi-version 2|3|all]``: compile a model folder (``fmus/<name>/``).

Heavy imports (numpy, fmpy) happen inside the commands so ``bench --help`` stays fast.
"""

from __future__ import annotations

import json
import sys

import click


@click.group()
def fmu():
    """Inspect, run and build FMUs."""


@fmu.command("build")
@click.argument("src_dir", type=click.Path(file_okay=False))
@click.option("--fmi-version", "version", type=click.Choice(["2", "3", "all"]), default="all",
              show_default=True, help="FMI version(s) to build.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="Output .fmu (one version only; default fmus/<name>.fmu / <name>.fmi3.fmu).")
@click.option("--werror", is_flag=True, help="Treat compiler warnings as errors.")
@click.option("--json", "as_json", is_flag=True, help="Print the built paths as JSON.")
def build_cmd(src_dir, version, output, werror, as_json):
    """Compile the C model in SRC_DIR into Co-Simulation FMU(s)."""
    from bench.blocks.fmu_build import build_fmu
    from bench.errors import ConfigError

    versions = (2, 3) if version == "all" else (int(version),)
    if output and len(versions) > 1:
        raise ConfigError("--output needs a single --fmi-version (2 or 3)")
    paths = [str(build_fmu(src_dir, fmi_version=v, out=output, werror=werror)) for v in versions]
    if as_json:
        click.echo(json.dumps({"built": paths}))
    else:
        for p in paths:
            click.echo(f"built {p}", err=True)
