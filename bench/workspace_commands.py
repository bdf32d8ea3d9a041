"""``bench init``: a starter workspace in the user's folder."""

from __future__ import annotations

import click


@click.command("init")
@click.argument("folder", type=click.Path(file_okay=False))
def init(folder):
    """Write a starter workspace into FOLDER (new or empty): a vehicle file, the spec table, one
    case per axis and their controllers, and a README.  It runs as it is:
    `cd FOLDER && bench run cases/roll_lqg.yaml`."""
    from bench.workspace import init_workspace

    files = init_workspace(folder)
    click.echo(f"bench init: wrote {len(files)} files into {folder}/; next: "
               f"cd {folder} && bench run cases/roll_lqg.yaml", err=True)
