"""``bench identify KIND`` and ``bench excite KIND``: the paper's Sec. 3.1 experiments as commands.

Every ``identify`` command reads ``--data FILE`` (CSV with a header row, or a bench MCAP with
signals named ``TOPIC:FIELD``) through :func:`bench.signals.load_signals`, prints a summary on
stderr (``--json``: one JSON object on stdout instead), and with ``-o params.yaml`` writes the
identified values into a vehicle parameter file started from ``--base`` (default: the paper's
``fmus/quadrotor/params.yaml``).
"""

from __future__ import annotations

import json

import click

KINDS_HELP = "pendulum, bifilar, period, thrust, drag, motor, delay"


def _common(write_params: bool = True, long_name: str = "--output"):
    """Options every identification shares.

    ``motor`` and ``delay`` use ``--output COL`` for the response signal, so there the
    parameter file is ``-o/--params``.
    """

    def deco(f):
        f = click.option("--plot", "plot", type=click.Path(dir_okay=False),
                         help="Write a PNG of the fit.")(f)
        f = click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")(f)
        if write_params:
            f = click.option("--base", type=click.Path(dir_okay=False),
                             help="Parameter file to start from (default: the paper's vehicle).")(f)
            f = click.option("-o", long_name, "params_out", type=click.Path(dir_okay=False),
                             help="Write a vehicle parameter file with the identified values.")(f)
        f = click.option("--data", required=True, type=click.Path(dir_okay=False),
                         help="Record: CSV (header row, time column) or bench MCAP.")(f)
        return f

    return deco


def _report(result: dict, *, as_json: bool, title: str) -> None:
    if as_json:
        click.echo(json.dumps(result))
        return
    click.echo(title, err=True)
    for key, value in result.items():
        text = "-" if value is None else (f"{value:.6g}" if isinstance(value, float) else str(value))
        click.echo(f"  {key:<24} {text}", err=True)


def _vehicle(base):
    from bench.vehicle import load_vehicle

    return load_vehicle(base)


def _write(updates: dict, output, *, kind: str, data: str, base) -> None:
    from bench.sysid.params_out import write_params

    write_params(updates, output, base=base, note=f"identified: bench identify {kind} --data {data}")
    click.echo(f"wrote {output} ({', '.join(updates)})", err=True)


@click.group(name="identify")
def identify():
    """Identify vehicle parameters from test-stand data (Sec. 3.1)."""


# -- moments of inertia ----------------------------------------------------------------------
def _swing_options(length: str, period: str):
    """The columns and mass a pendulum experiment reads (``length`` and ``period``: what they hold)."""

    def deco(f):
        f = click.option("--mass", type=float, help="Vehicle mass m [kg] (default: the base file's).")(f)
        f = click.option("--period", "period_col", default="period", show_default=True,
                         help=f"Column: {period} [s].")(f)
        return click.option("--length", "length_col", default="length", show_default=True,
                            help=f"Column: {length} [m].")(f)

    return deco


@identify.command()
@_common()
@_swing_options("wire length Δd", "swing period T")
@click.option("--axis", type=click.Choice(["x", "y", "xy"]), default="xy", show_default=True,
              help="Which inertia -o writes (xy: both, the paper's symmetry).")
def pendulum(data, length_col, period_col, mass, axis, params_out, base, as_json, plot):
    """I_xx / I_yy and d0 from a simple pendulum, equation (20)."""
    from bench.signals import load_signals
    from bench.sysid.pendulum import fit_pendulum

    v = _vehicle(base)
    m = v.mass_kg if mass is None else mass
    sig = load_signals(data, [length_col, period_col], require_time=False)
    fit = fit_pendulum(sig.values(length_col), sig.values(period_col), mass_kg=m,
                       gravity_m_s2=v.gravity_m_s2, source=str(data))
    _report({"inertia_kg_m2": fit.inertia_kg_m2, "d0_m": fit.offset_m, "r2": fit.r2},
            as_json=as_json, title=f"simple pendulum, eq. (20), m = {m:g} kg")
    if plot:
        from bench.sysid.plots import plot_inertia

        plot_inertia(fit, plot, kind="pendulum", mass_kg=m, gravity_m_s2=v.gravity_m_s2)
    if params_out:
        keys = {"x": ["ixx_kg_m2"], "y": ["iyy_kg_m2"], "xy": ["ixx_kg_m2", "iyy_kg_m2"]}[axis]
        _write({k: fit.inertia_kg_m2 for k in keys}, params_out, kind="pendulum", data=data, base=base)


@identify.command()
@_common()
@_swing_options("wire length Δh", "twist period T")
@click.option("--spacing", type=float, required=True,
              help="Wire spacing D [m] (the paper does not give it).")
def bifilar(data, length_col, period_col, mass, spacing, params_out, base, as_json, plot):
    """I_zz and h0 from a bifilar pendulum, equation (21)."""
    from bench.signals import load_signals
    from bench.sysid.pendulum import fit_bifilar

    v = _vehicle(base)
    m = v.mass_kg if mass is None else mass
    sig = load_signals(data, [length_col, period_col], require_time=False)
    fit = fit_bifilar(sig.values(length_col), sig.values(period_col), mass_kg=m, spacing_m=spacing,
                      gravity_m_s2=v.gravity_m_s2, source=str(data))
    _report({"inertia_kg_m2": fit.inertia_kg_m2, "h0_m": fit.offset_m, "r2": fit.r2},
            as_json=as_json, title=f"bifilar pendulum, eq. (21), m = {m:g} kg, D = {spacing:g} m")
    if plot:
        from bench.sysid.plots import plot_inertia

        plot_inertia(fit, plot, kind="bifilar", mass_kg=m, gravity_m_s2=v.gravity_m_s2,
                     spacing_m=spacing)
    if params_out:
        _write({"izz_kg_m2": fit.inertia_kg_m2}, params_out, kind="bifilar", data=data, base=base)


@identify.command()
@_common(write_params=False)
@click.option("--angle", "angle_col", required=True, help="Signal: swing angle (IMU).")
def period(data, angle_col, as_json, plot):
    """Swing period from an IMU angle trace by zero crossings, section 3.1.2."""
    from bench.signals import load_signals
    from bench.sysid.period import swing_period

    sig = load_signals(data, [angle_col])
    t, x = sig[angle_col]
    fit = swing_period(t, x, source=str(data))
    _report({"period_s": fit.period_s}, as_json=as_json,
            title=f"swing period from {len(fit.crossings_s)} zero crossings")
    if plot:
        from bench.sysid.plots import plot_period

        plot_period(t, x, fit, plot)


# -- thrust and drag -------------------------------------------------------------------------
def _static(kind, data, command_col, speed_col, load_col, modified, params_out, base, as_json, plot):
    from bench.signals import load_signals
    from bench.sysid.thrust import fit_static

    sig = load_signals(data, [command_col, speed_col, load_col], require_time=False)
    fit = fit_static(sig.values(command_col), sig.values(speed_col), sig.values(load_col),
                     kind=kind, modified=modified, source=str(data))
    k, b = ("k_d", "b_d") if kind == "drag" else ("k_t", "b_t")
    _report({k: fit.coeff, b: fit.gain, "b_omega": fit.b_omega,
             "consistency_percent": fit.consistency_percent, "r2": fit.r2}, as_json=as_json,
            title=f"{kind} stand, eq. (5)-(9) ({'M_cmd' if modified else 'M*_cmd'} commands)")
    if plot:
        from bench.sysid.plots import plot_static

        plot_static(fit, plot)
    if params_out:
        keys = (("drag_coeff", "drag_gain_nm") if kind == "drag" else ("thrust_coeff", "thrust_gain_n"))
        _write({keys[0]: fit.coeff, keys[1]: fit.gain, "speed_gain_rad_s": fit.b_omega}, params_out,
               kind=kind, data=data, base=base)


def _static_options(load_name: str, unit: str):
    def deco(f):
        f = click.option("--modified", is_flag=True,
                         help="Commands are already M_cmd = (M*_cmd)^2, not the ESC's M*_cmd.")(f)
        f = click.option(f"--{load_name}", "load_col", default=load_name, show_default=True,
                         help=f"Column: load-cell {load_name} [{unit}].")(f)
        f = click.option("--speed", "speed_col", default="speed", show_default=True,
                         help="Column: propeller speed ω [rad/s].")(f)
        f = click.option("--command", "command_col", default="command", show_default=True,
                         help="Column: motor command M*_cmd (0-1).")(f)
        return f

    return deco


@identify.command()
@_common()
@_static_options("thrust", "N")
def thrust(**kw):
    """K_T, b_T, b_omega from a thrust stand, equations (5), (7), (8)."""
    _static("thrust", **kw)


@identify.command()
@_common()
@_static_options("torque", "N·m")
def drag(**kw):
    """K_d, b_d, b_omega from a torque stand, equations (6), (7), (9)."""
    _static("drag", **kw)


# -- motor dynamics and delay ----------------------------------------------------------------
def _dyn_signals(path, input_col, output_col):
    from bench.errors import DataError
    from bench.signals import load_signals

    sig = load_signals(path, [input_col, output_col])
    (tu, u), (ty, y) = sig[input_col], sig[output_col]
    if len(tu) != len(ty) or (len(tu) and not (tu == ty).all()):
        import numpy as np

        if len(tu) < 2:
            raise DataError(f"{path}: {input_col}: expected at least 2 samples, got {len(tu)}")
        # MCAP topics may be sampled apart: hold the command (ZOH) at the output's samples
        idx = np.clip(np.searchsorted(tu, ty, side="right") - 1, 0, len(tu) - 1)
        u = u[idx]
    return ty, u, y


@identify.command()
@_common(long_name="--params")
@click.option("--input", "input_col", default="m_cmd", show_default=True,
              help="Signal: command M_cmd.")
@click.option("--output", "output_col", default="thrust", show_default=True,
              help="Signal: measured thrust [N] (or torque, with --quantity torque).")
@click.option("--validate", "validate_path", type=click.Path(dir_okay=False),
              help="Second record (Table 2's square-wave chirp) to validate on; same signal names.")
@click.option("--quantity", type=click.Choice(["thrust", "torque"]), default="thrust",
              show_default=True, help="What the output is: -o writes b_T or b_d.")
def motor(data, input_col, output_col, validate_path, quantity, params_out, base, as_json, plot):
    """omega_m and b of b/(s/omega_m + 1) from a chirp record, Table 2."""
    from bench.sysid.motor import compare, fit_motor

    t, u, y = _dyn_signals(data, input_col, output_col)
    fit = fit_motor(t, u, y, source=str(data))
    val = None
    if validate_path:
        tv, uv, yv = _dyn_signals(validate_path, input_col, output_col)
        val = compare(fit, tv, uv, yv, source=str(validate_path))
    _report({"cutoff_rad_s": fit.cutoff_rad_s, "gain": fit.gain, "r2": fit.r2,
             "fit_percent": fit.fit_percent,
             "r2_validation": val.r2 if val else None,
             "fit_percent_validation": val.fit_percent if val else None},
            as_json=as_json, title="motor model b/(s/omega_m + 1), output-error fit")
    if plot:
        from bench.sysid.plots import plot_dynamic

        recs = [(f"identification: {data} (fit {fit.fit_percent:.1f} %)", t, y, fit.simulated)]
        if val:
            recs.append((f"validation: {validate_path} (fit {val.fit_percent:.1f} %)", tv, yv,
                         val.simulated))
        plot_dynamic(recs, plot, title=f"ω_m = {fit.cutoff_rad_s:.3f} rad/s, b = {fit.gain:.4g}",
                     zoom_s=2.0)
    if params_out:
        gain_key = "drag_gain_nm" if quantity == "torque" else "thrust_gain_n"
        _write({"motor_cutoff_rad_s": fit.cutoff_rad_s, gain_key: fit.gain}, params_out, kind="motor",
               data=data, base=base)


@identify.command()
@_common(long_name="--params")
@click.option("--input", "input_col", required=True, help="Signal: the command.")
@click.option("--output", "output_col", required=True, help="Signal: the response.")
@click.option("--integrators", type=click.IntRange(0, 2), default=0, show_default=True,
              help="Integrators from command to response (0 thrust/speed, 1 rate, 2 angle).")
@click.option("--max-delay", type=float, default=0.5, show_default=True,
              help="Largest delay searched [s].")
@click.option("--axis", type=click.Choice(["roll", "pitch", "yaw", "altitude"]),
              help="Which delay_s entry -o writes (required with -o).")
def delay(data, input_col, output_col, integrators, max_delay, axis, params_out, base, as_json, plot):
    """Transport delay from a command to the response onset, section 3.1.5."""
    from bench.errors import ConfigError
    from bench.sysid.delay import estimate_delay

    if params_out and not axis:
        raise ConfigError("delay -o: expected --axis roll|pitch|yaw|altitude (which delay to write)")
    t, u, y = _dyn_signals(data, input_col, output_col)
    fit = estimate_delay(t, u, y, integrators=integrators, max_delay_s=max_delay, source=str(data))
    _report({"delay_s": fit.delay_s}, as_json=as_json,
            title=f"delay (joint fit with a {fit.cutoff_rad_s:.3g} rad/s lag, "
                  f"fit {fit.fit_percent:.1f} %)")
    if plot:
        from bench.sysid.plots import plot_dynamic

        plot_dynamic([(f"{data}: {output_col}", t, y, fit.simulated)], plot,
                     title=f"delay {fit.delay_s * 1e3:.1f} ms")
    if params_out:
        _write({f"delay_s.{axis}": fit.delay_s}, params_out, kind="delay", data=data, base=base)


# -- excitation ------------------------------------------------------------------------------
@click.group(name="excite")
def excite():
    """Write the excitation signals of Table 2 (CSV or MCAP) for a test stand."""


def _excite_command(kind: str):
    from bench.sysid.excite import TABLE2

    mean0, amp0 = TABLE2[kind]

    @click.option("--mean", type=float, default=mean0, show_default=True, help="Mean (M_cmd).")
    @click.option("--amplitude", type=float, default=amp0, show_default=True, help="Amplitude (M_cmd).")
    @click.option("--f0", type=float, default=0.0, show_default=True, help="Start frequency [Hz].")
    @click.option("--f1", type=float, default=10.0, show_default=True, help="End frequency [Hz].")
    @click.option("--duration", type=float, default=60.0, show_default=True, help="Length [s].")
    @click.option("--rate", type=float, default=1000.0, show_default=True, help="Sample rate [Hz].")
    @click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
                  help="Output file: .csv (time,m_cmd,m_star_cmd) or .mcap (/excite/command).")
    def cmd(mean, amplitude, f0, f1, duration, rate, output):
        from bench.sysid.excite import excitation, write_excitation

        exc = excitation(kind, mean=mean, amplitude=amplitude, f0=f0, f1=f1, duration=duration,
                         rate=rate)
        write_excitation(exc, output)
        click.echo(f"wrote {output}: {kind}, {len(exc.time)} samples, M_cmd {mean:g} ± {amplitude:g}, "
                   f"{f0:g}-{f1:g} Hz over {duration:g} s", err=True)

    return cmd


excite.add_command(click.command(name="chirp", help="Sine chirp (Table 2 excitation).")(
    _excite_command("chirp")))
excite.add_command(click.command(name="square-chirp",
                                 help="Square-wave chirp (Table 2 validation).")(
    _excite_command("square-chirp")))

identify.help = f"Identify vehicle parameters from test-stand data (Sec. 3.1): {KINDS_HELP}."
