"""Command-line entry point: ``bench``.

Thin on purpose: each command parses its arguments and calls one library function.  Command
groups live next to the code they drive (``bench/<area>/commands.py``) and are imported only when
invoked, so ``bench --help`` and ``bench fmu run`` start fast (no numpy/scipy/control at start-up
beyond what the command needs).

Conventions (docs/design.md): ``--json`` prints JSON on stdout and nothing else there; tables, progress
and warnings go to stderr.  Exit codes: 0 ok/pass, 1 spec failed, 2 error.  Any
:class:`bench.errors.BenchError` becomes one line on stderr, never a traceback.
"""

from __future__ import annotations

import atexit
import gc
import importlib
import os
import signal
import sys
import threading
import warnings

import click

# One BLAS thread per process, unless the user chose otherwise; set before numpy is imported.
# bench's matrices are tiny (3-5 states): OpenBLAS's threads only cost there, and on a loaded
# 2-core machine each small threaded solve (scipy's Riccati solvers) waited ~25 ms for a core
# instead of taking 15 us.  Worker processes (``--workers``) inherit it; parallelism is theirs.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

#: command name -> ("module", "attribute", "one-line help"); imported lazily on use
COMMANDS: dict[str, tuple[str, str, str]] = {
    "fmu": ("bench.blocks.fmu_commands", "fmu", "Inspect, run and build FMUs."),
    "sim": ("bench.cosim.commands", "sim", "Simulate a system YAML (no specs) and write a CSV."),
    "plant": ("bench.plants.commands", "plant", "Quadrotor plant tools (linearize)."),
    "design": ("bench.control.commands", "design", "Design a controller; reproduce the paper's tables."),
    "schema": ("bench.schema_commands", "schema", "Write the JSON Schema of a bench file kind."),
    "init": ("bench.workspace_commands", "init", "Write a starter workspace (vehicle, specs, cases)."),
    "run": ("bench.cases.commands", "run", "Run one test case against its specs."),
    "regress": ("bench.cases.commands", "regress", "Run every test case (nightly regression)."),
    "sweep": ("bench.cases.sweep_commands", "sweep", "Monte Carlo sweep of a test case."),
    "log": ("bench.recording.commands", "log", "Inspect, plot, export and recover MCAP logs."),
    "report": ("bench.review.commands", "report", "Write a self-contained HTML report of a log."),
    "hil": ("bench.hil.commands", "hil", "Hardware-in-the-loop session against real devices."),
    "emulate": ("bench.hil.emulate_commands", "emulate", "Emulated rig (ESC over CAN, IMU over serial)."),
    "identify": ("bench.sysid.commands", "identify", "Identify vehicle parameters from test-stand data."),
    "excite": ("bench.sysid.commands", "excite", "Write excitation signals (Table 2)."),
    "diagnose": ("bench.diagnose.commands", "diagnose", "Find the physics a model leaves out."),
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use."""

    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        spec = COMMANDS.get(name)
        if spec is None:
            return None
        module, attr, help_text = spec
        try:
            return getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            if ctx.resilient_parsing or "--help" in sys.argv and len(sys.argv) <= 2:
                return click.Command(name, help=help_text + " (not available)")
            raise click.ClickException(f"command {name!r} is not available: {exc}") from exc

    def format_commands(self, ctx, formatter):
        # list commands from the table without importing them (fast --help)
        rows = [(name, spec[2]) for name, spec in sorted(COMMANDS.items())]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="bench")
@click.option("--trust", "trusted", multiple=True, metavar="MODULE",
              help="Trust this workspace module's plant classes (repeatable; see README: "
                   "trusted code). Files never run code that is not trusted.")
def cli(trusted):
    """bench: co-simulation and HIL test bench for quadrotor flight controllers."""
    if trusted:
        import os

        from bench.blocks.trust import ENV, Trust

        Trust.from_environment(trusted)  # refuse a malformed name here, in one line
        # the processes bench starts (emulated rig, local workers) inherit the trust this way
        os.environ[ENV] = ",".join([*trusted, *filter(None, os.environ.get(ENV, "").split(","))])


_frozen_at_exit = False


def _freeze_objects_at_exit() -> None:
    """At interpreter exit, move every live object out of the cyclic collector's reach
    (``gc.freeze``), once per process.

    A command ends with every object of its start-up still alive (~60 k: modules, classes,
    pydantic's schemas).  The interpreter's last collections traverse them all and then free
    every reference cycle among them one by one -- 0.12-0.2 CPU s of a 0.9 s ``bench run`` or
    ``bench diagnose`` here, more than the work of the command.  Frozen, they are left to the
    operating system like the rest of the process's memory.  What must happen at exit still
    does: every atexit handler runs (those registered during the command, ``weakref.finalize``'s
    that removes an FMU's scratch folder among them, before this one: last in, first out), and
    objects freed by reference counting during the interpreter's teardown are finalized as
    before.  Only reference cycles alive at exit are not collected: bench closes its files and
    logs explicitly, never through the collector.  A program that calls :func:`main` itself
    keeps a normal collector until it exits.
    """
    global _frozen_at_exit
    if not _frozen_at_exit:
        atexit.register(gc.freeze)
        _frozen_at_exit = True


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; turn bench errors into one line and exit code 2."""
    from bench.errors import BenchError

    _freeze_objects_at_exit()

    # numerical libraries warn on stderr about overflow/invalid values that bench checks itself
    # (a non-finite result is an error naming the block or the fit): no second stderr line
    warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"(numpy|scipy|control)\b")
    if hasattr(signal, "SIGXFSZ") and threading.current_thread() is threading.main_thread():
        # a file size limit (ulimit -f) then fails the write with EFBIG, which the recorder
        # reports in one line, instead of killing the process with a core dump
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        # non-standalone click returns the code of ctx.exit(code) instead of raising it
        code = cli.main(args=argv, prog_name="bench", standalone_mode=False)
        return code if isinstance(code, int) else 0
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.exceptions.Abort:
        click.echo("bench: aborted", err=True)
        return 130
    except click.ClickException as exc:
        click.echo(f"bench: error: {_bounded_lines(exc.format_message())}", err=True)
        return 2
    except BenchError as exc:
        click.echo(f"bench: error: {_bounded_lines(str(exc))}", err=True)
        return exc.exit_code
    except KeyboardInterrupt:
        click.echo("bench: interrupted", err=True)
        return 130
    except BrokenPipeError:
        return 0


#: longest error line printed, ``bench: error: `` included [characters]: a message quoting a
#: huge value is cut, never flooded
MAX_ERROR_LINE = 500


def _bounded_lines(text: str) -> str:
    n = MAX_ERROR_LINE - len("bench: error: ")
    return "\n".join(line if len(line) <= n else line[:n - 3] + "..."
                     for line in text.splitlines() or [""])


def exit_with(code: int) -> None:
    """Used by commands to end with a specific exit code (1 = spec failure)."""
    raise click.exceptions.Exit(code)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
