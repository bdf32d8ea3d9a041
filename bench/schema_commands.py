"""``bench schema KIND``: the JSON Schema of a bench file kind, for editors and CI checks."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import click

from bench.yamlio import FILE_KINDS as KINDS


def schema_of(kind: str) -> dict:
    """JSON Schema (draft 2020-12, as pydantic writes it) of ``kind``."""
    module, attr = KINDS[kind]
    model = getattr(importlib.import_module(module), attr)
    schema = model.model_json_schema()
    schema.setdefault("$schema", "https://json-schema.org/draft/2020-12/schema")
    schema.setdefault("title", f"bench {kind} file")
    return schema


@click.command("schema")
@click.argument("kind", type=click.Choice(sorted(KINDS)))
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Write here instead of stdout.")
def schema(kind, output):
    """Write the JSON Schema of a KIND file (case, controller, model, system, specs, vehicle)."""
    text = json.dumps(schema_of(kind), indent=2) + "\n"
    if output:
        Path(output).write_text(text)
        click.echo(f"wrote {output}", err=True)
    else:
        click.echo(text, nl=False)
