"""``bench sim SYSTEM.yaml|SYSTEM.ssp -o out.csv [--stop-time T] [--json]``: run a system without specs.

A ``.ssp`` file (System Structure and Parameterization: FMUs, connections, parameter bindings)
runs like a system file (:mod:`bench.blocks.fmu_ssp`); its step is the SSD's or ``--step-size``.

Writes a CSV with ``time`` [s] and one column per block output (``block.port``), every tick.
Progress goes to stderr (a bar for long runs when stderr is a terminal), then one summary line;
``--json`` prints the summary as JSON on stdout instead (the CSV then needs ``-o``).
Exit codes: 0 ran (also when a block ended the run early, which the summary reports), 2 error.
"""

from __future__ import annotations

import json
import sys

import click

#: runs with at least this many ticks get a progress bar (on a terminal)
PROGRESS_MIN_TICKS = 50_000


class _Progress:
    """Observer driving a rich progress bar on stderr, refreshed about 200 times per run."""

    def __init__(self, n_ticks: int, label: str):
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        self.every = max(1, n_ticks // 200)
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(),
                            TextColumn("{task.percentage:>3.0f}%"), TimeRemainingColumn(),
                            console=Console(stderr=True), transient=True)
        self.task = self.bar.add_task(label, total=n_ticks)
        self.k0 = None

    def start(self, master) -> None:
        self.bar.start()

    def tick(self, k, t, Y) -> None:
        if self.k0 is None:
            self.k0 = k
        if (k - self.k0) % self.every == 0:
            self.bar.update(self.task, completed=k - self.k0)

    def finish(self, result) -> None:
        self.bar.stop()


class _CsvRows:
    """Observer streaming every tick to CSV in blocks of rows (memory stays flat on long runs)."""

    def __init__(self, fh, block_rows: int = 10_000):
        import numpy as np

        self.fh, self.n, self.np = fh, block_rows, np
        self.rows = None
        self.i = 0

    def start(self, master) -> None:
        import csv

        self.writer = csv.writer(self.fh, lineterminator="\n")
        self.writer.writerow(["time", *master.names])
        self.rows = self.np.empty((self.n, 1 + len(master.names)))

    def tick(self, k, t, Y) -> None:
        row = self.rows[self.i]
        row[0] = t
        row[1:] = Y
        self.i += 1
        if self.i == self.n:
            self.flush()

    def flush(self) -> None:
        if self.rows is not None and self.i:
            self.writer.writerows([repr(v) for v in r] for r in self.rows[:self.i].tolist())
        self.i = 0

    def finish(self, result) -> None:
        self.flush()


@click.command("sim")
@click.argument("system_file", metavar="SYSTEM.yaml|SYSTEM.ssp", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False, writable=True),
              help="CSV file to write (default: stdout).")
@click.option("--stop-time", type=float, default=None, metavar="T",
              help="Run length [s] (default: the file's stop_time_s).")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary on stdout (needs -o).")
@click.option("--no-progress", is_flag=True, help="Never show a progress bar.")
@click.option("--step-size", type=float, default=None, metavar="H",
              help="Communication step [s] of an SSP file (default: the SSD's FixedStepMaster).")
def sim(system_file, output, stop_time, as_json, no_progress, step_size):
    """Simulate SYSTEM.yaml or SYSTEM.ssp (blocks, connections, rates; no specs) and write every
    output to CSV.

    \b
    Example:
      bench sim testcases/systems/example.yaml -o example.csv --stop-time 2
      bench sim chain.ssp -o chain.csv
    """
    from bench.cosim.master import Master
    from bench.cosim.yaml_system import check_run_length, load_system
    from bench.errors import ConfigError

    if as_json and not output:
        raise ConfigError("--json prints the summary on stdout, so give the CSV a file with -o")
    if str(system_file).lower().endswith(".ssp"):
        from bench.blocks.fmu_ssp import load_ssp  # the FMU area, below the CLI

        system = load_ssp(system_file, step_s=step_size)
    elif step_size is not None:
        raise ConfigError("--step-size is for SSP files; a system file sets its step_s")
    else:
        system = load_system(system_file)
    T = stop_time if stop_time is not None else system.metadata.get("stop_time_s")
    if T is None:
        raise ConfigError(f"{system_file}: no run length: give --stop-time T or stop_time_s in the file")
    T = check_run_length(T, system.step_s, what="--stop-time" if stop_time is not None
                         else f"{system_file}: stop_time_s")
    master = Master(system)
    n_ticks = round(T / system.step_s)
    observers = []
    if not no_progress and n_ticks >= PROGRESS_MIN_TICKS and sys.stderr.isatty():
        observers.append(_Progress(n_ticks, f"sim {system_file}"))
    if output:
        try:
            fh = open(output, "w", newline="", encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"-o {output}: cannot write: {exc.strerror}") from None
        with fh:
            result = master.run(T, history=False, observers=[_CsvRows(fh), *observers])
    else:
        result = master.run(T, history=False, observers=[_CsvRows(sys.stdout), *observers])
    summary = {
        "system": str(system_file),
        "output": output,
        "step_s": system.step_s,
        "stop_time_s": result.stop_time,
        "ticks": result.ticks,
        "signals": len(result.names),
        "stopped_by": result.stopped_by,
        "stop_reason": result.stop_reason,
        "wall_s": round(result.wall_s, 6),
        "realtime_factor": round(result.realtime_factor, 1),
    }
    if as_json:
        click.echo(json.dumps(summary))
    else:
        early = (f"; stopped early by {result.stopped_by}: {result.stop_reason}"
                 if result.stopped_by else "")
        click.echo(f"sim: {result.ticks} ticks to t = {result.stop_time:g} s, "
                   f"{len(result.names)} signals, {result.wall_s:.3g} s wall "
                   f"({result.realtime_factor:.0f}x real time){early}"
                   + (f" -> {output}" if output else ""), err=True)
