"""``bench emulate rig``: the emulated rig in its own process (see :mod:`bench.hil.emulator`)."""

from __future__ import annotations

import click


@click.group()
def emulate():
    """Emulated devices standing in for the vehicle (ESC over CAN, IMU over serial)."""


@emulate.command("rig")
@click.option("--can", "can_url", default="pty", show_default=True,
              help="'pty' (new pty pair, slcan adapter side) or a serial device/pyserial URL.")
@click.option("--serial", "serial_url", default="pty", show_default=True,
              help="'pty' (new pty pair) or a serial device/pyserial URL for the emulated BNO055.")
@click.option("--baud", default=115200, show_default=True, help="BNO055 UART baud rate (paces the bytes).")
@click.option("--plant", default="quadrotor", show_default=True, help="Block kind of the plant.")
@click.option("--param", "params", multiple=True, metavar="KEY=VALUE",
              help="Plant parameter (YAML value), e.g. --param rig=roll --param phi0=0.1.")
@click.option("--fault", "faults", multiple=True, metavar="KIND@T[:P]",
              help="Fault T s after the first non-zero command (T = start: from the start): "
                   "imu_silent, garbage[:noise|prefix], can_drop[:p], esc_status_stop, latency[:s], "
                   "can_close, overrun[:p].")
@click.option("--esc-timeout", default=0.1, show_default=True, help="ESC command timeout [s].")
@click.option("--log", "log_path", type=click.Path(dir_okay=False),
              help="JSON-lines log of what the devices saw.")
@click.option("--duration", type=float, help="Stop after this many seconds (default: until SIGTERM/Ctrl-C).")
@click.option("--imu-mapping", "mapping", metavar="JSON",
              help="BNO055 axes/Euler mapping as in a case's hil.imu.mapping, e.g. "
                   '\'{"axes": [[0,1,0],[1,0,0],[0,0,-1]], "euler": ["-pitch", "-roll", "heading"]}\'.')
@click.option("--command-delay", type=float, default=None,
              help="Delay [s] between the ESC and the plant (default: the vehicle's delay_s for the "
                   "rig axis).")
@click.option("--realtime/--no-realtime", default=True, show_default=True,
              help="Ask for SCHED_FIFO (the JSON line says whether it was granted).")
@click.option("--faults-on-device", is_flag=True,
              help="Allow --fault with a real port (--can or --serial not 'pty'): faults then reach "
                   "real hardware.")
@click.option("--liveness-fd", type=int, default=None, hidden=True,
              help="Read end of the spawning bench's liveness pipe: the rig stops when it closes.")
def rig(can_url, serial_url, baud, plant, params, faults, esc_timeout, log_path, duration, mapping,
        command_delay, realtime, faults_on_device, liveness_fd):
    """Run a plant in real time behind an emulated DroneCAN ESC and BNO055.

    Prints the device paths as one JSON line on stdout, e.g.
    {"can": {"interface": "slcan", "channel": "/dev/pts/5"}, "serial": "/dev/pts/6", ...}.
    """
    from bench.errors import ConfigError
    from bench.hil.emulator import run_rig
    from bench.yamlio import load_yaml_text

    real = [f"--{name} {url}" for name, url in (("can", can_url), ("serial", serial_url)) if url != "pty"]
    if faults and real and not faults_on_device:
        raise ConfigError(f"--fault with a real port ({', '.join(real)}): the faults would reach the "
                          "hardware on that port; add --faults-on-device to mean it")

    plant_params = {}
    for item in params:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--param {item!r}: expected KEY=VALUE")
        plant_params[key] = load_yaml_text(value, source=f"--param {key}")
    imu_mapping = None
    if mapping:
        import json

        from bench.hil.bno055 import ImuMapping

        try:
            imu_mapping = ImuMapping.from_config(json.loads(mapping))
        except (json.JSONDecodeError, TypeError) as exc:
            raise ConfigError(f"--imu-mapping: expected a JSON mapping (axes, euler, offsets_rad): "
                              f"{exc}") from None
    run_rig(can=can_url, serial=serial_url, baud=baud, plant=plant, plant_params=plant_params,
            faults=list(faults), log_path=log_path, esc_timeout_s=esc_timeout, duration_s=duration,
            realtime=realtime, command_delay_s=command_delay, mapping=imu_mapping,
            liveness_fd=liveness_fd)
