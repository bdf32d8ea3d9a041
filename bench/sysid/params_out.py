"""Write identified values into a vehicle parameter file (schema: :class:`bench.vehicle.VehicleParams`).

Usage: ``write_params({"thrust_gain_n": 9.05}, "my_vehicle.yaml", note="bench identify motor
stand.csv")`` (the shipped vehicle with b_T replaced; returns the validated parameters).

The output is the base file (default: the paper's ``fmus/quadrotor/params.yaml``) with only the
identified keys' values replaced, line by line, so its other values and comments survive; each
replaced line's comment says what identified it, from which data file, and when (UTC). Keys the base
file leaves to their defaults are appended with the same comment. The result is read back with
:func:`bench.vehicle.load_vehicle` before it is written, so a file that the plants cannot read is
never produced.
"""

from __future__ import annotations

import datetime as _dt
import re
from pathlib import Path

from bench.errors import ConfigError
from bench.vehicle import DEFAULT_PARAMS, VehicleParams


def yaml_float(value: float) -> str:
    """A float PyYAML's safe loader reads back as a float (it needs a dot before an exponent)."""
    s = f"{float(value):.6g}"
    mant, _, exp = s.partition("e")
    if "." not in mant:
        mant += ".0"
    return mant + (f"e{exp}" if exp else "")


def _replace(lines: list[str], index: int, key: str, value: str, note: str, indent: str) -> None:
    lines[index] = f"{indent}{key}: {value}  # {note}\n"


def write_params(updates: dict[str, float], output: str | Path, *, note: str,
                 base: str | Path | None = None) -> VehicleParams:
    """Write ``base`` with ``updates`` applied to ``output`` and return the validated parameters.

    Parameters
    ----------
    updates : dict of str -> float
        Schema keys to replace; ``"delay_s.roll"`` addresses a nested key.
    output : path
        File to write.
    note : str
        Comment for each replaced line (what identified it, from what).
    base : path, optional
        Starting file (default: the paper's vehicle).

    Raises
    ------
    ConfigError
        Unknown key, unreadable base file, or a result that does not validate.
    """
    from bench.vehicle import load_vehicle
    from bench.yamlio import load_yaml, load_yaml_text, validate

    src = Path(base) if base is not None else DEFAULT_PARAMS
    data = load_yaml(src) or {}
    text = src.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines[-1] += "\n"
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%MZ")
    comment = f"{note}, {stamp}"
    fields = VehicleParams.model_fields
    appended: list[str] = []
    for dotted, value in updates.items():
        key, _, sub = dotted.partition(".")
        if key not in fields or (sub and key != "delay_s"):
            raise ConfigError(f"parameter {dotted!r}: not a key of the vehicle schema")
        text_value = yaml_float(value)
        if not sub:
            if key in getattr(data, "lines", {}):
                _replace(lines, data.lines[key] - 1, key, text_value, comment, "")
            else:
                appended.append(f"{key}: {text_value}  # {comment}\n")
            continue
        block = data.get("delay_s") if isinstance(data, dict) else None
        if isinstance(block, dict) and sub in getattr(block, "lines", {}):
            m = re.match(r"\s*", lines[block.lines[sub] - 1])
            _replace(lines, block.lines[sub] - 1, sub, text_value, comment, m.group(0))
        elif isinstance(block, dict) and getattr(block, "lines", None):
            last = max(block.lines.values()) - 1
            indent = re.match(r"\s*", lines[last]).group(0)
            lines.insert(last + 1, f"{indent}{sub}: {text_value}  # {comment}\n")
            data = load_yaml_text("".join(lines), source=str(src))  # lines moved: re-read
        else:
            appended.append(f"delay_s:\n  {sub}: {text_value}  # {comment}\n")
    out_text = "".join(lines + appended)
    params = validate(VehicleParams, load_yaml_text(out_text, source=str(output)), source=str(output))
    out = Path(output)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(out_text, encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write: {exc.strerror}") from None
    load_vehicle(out)  # the file as the plants will read it
    return params
