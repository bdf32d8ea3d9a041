"""``bench hil CASE.yaml [--arm]`` and ``bench hil motor-test CASE.yaml --arm --motor N``."""

from __future__ import annotations

import json

import click

from bench.workspace import LOG_DIR_HELP


class _CaseOrCommand(click.Group):
    """``bench hil CASE.yaml`` runs a session; ``bench hil motor-test ...`` is a subcommand."""

    def parse_args(self, ctx, args):
        """A first argument that is no subcommand (nor an option) is a case file: a session."""
        if args and args[0] not in self.commands and not args[0].startswith("-"):
            args = ["session", *args]
        return super().parse_args(ctx, args)


@click.group(cls=_CaseOrCommand)
def hil():
    """Hardware-in-the-loop session: ESCs over CAN, the IMU over serial, real time.

    bench hil CASE.yaml [--arm]: pre-flight, then the case's controller against the hardware
    (without --arm every command sent is zero).  bench hil motor-test CASE.yaml --arm --motor N.
    """


def _print(out, as_json: bool) -> None:
    from bench.cli import exit_with

    if as_json:
        click.echo(json.dumps(out.as_dict(), indent=2, default=str))
    else:
        if out.timing:
            from bench.hil.realtime import TimingStats

            click.echo("timing: " + TimingStats(**out.timing).line(), err=True)
        for note in out.notes:
            if not note.startswith(("motor test", "timing: ")):
                click.echo(f"note: {note}", err=True)
        if out.result and out.armed and not out.reason:
            from bench.cases.commands import print_result
            from bench.cases.result import CaseResult

            try:
                print_result(CaseResult(**out.result))
            except TypeError:
                click.echo(json.dumps(out.result.get("specs", []), indent=2), err=True)
        motor = next((n for n in out.notes if n.startswith("motor test")), None)
        status = f"FAILSAFE {out.reason}: {out.detail}" if out.reason else (
            "dry run complete (not armed)" if not out.armed
            else f"{motor} complete" if motor else "session complete")
        click.echo(f"{status}; log {out.record or 'not recorded'}", err=True)
    exit_with(out.exit_code)


@hil.command("session", hidden=True)
@click.argument("case_file", type=click.Path(dir_okay=False))
@click.option("--arm", is_flag=True, help="Allow non-zero motor commands (after a passed pre-flight).")
@click.option("--duration", type=float, help="Session length [s] (default: hil.duration_s or the case's).")
@click.option("--no-record", is_flag=True, help="Do not write the MCAP log.")
@click.option("--json", "as_json", is_flag=True, help="Print the session result JSON on stdout.")
@click.option("--log-dir", type=click.Path(file_okay=False), help=LOG_DIR_HELP)
def session(case_file, arm, duration, no_record, as_json, log_dir):
    """Run CASE_FILE against the hardware (exit 0 pass, 1 spec failure or failsafe, 2 error)."""
    from bench.hil.session import run_session

    _print(run_session(case_file, arm=arm, record=not no_record, duration_s=duration,
                       log_dir=log_dir), as_json)


@hil.command("motor-test")
@click.argument("case_file", type=click.Path(dir_okay=False))
@click.option("--arm", is_flag=True, help="Required: this spins a motor.")
@click.option("--motor", type=int, required=True, help="Motor 1..4 (eq. 10 numbering).")
@click.option("--json", "as_json", is_flag=True)
@click.option("--log-dir", type=click.Path(file_okay=False), help=LOG_DIR_HELP)
def motor_test(case_file, arm, motor, as_json, log_dir):
    """Spin one motor at a low command (hil.motor_test) for a few seconds."""
    from bench.hil.session import run_motor_test

    _print(run_motor_test(case_file, motor=motor, arm=arm, log_dir=log_dir), as_json)
