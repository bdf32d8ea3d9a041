"""fmu / python model cards for the diagnosis: replayed through their linearisation.

Usage: ``model, fixed, info = linearize_card(card)`` (the linear model, the effects fixed by
the plant such as ``input_delay`` [s], and ``info`` with ``linearize_s`` [s]).

The fast replay needs a linear model (exact ZOH, per-window free response), so a nonlinear plant
card is linearised first (ours): the quadrotor (Python plant or FMU) numerically around hover by
:func:`bench.plants.linearize.linearize` (central differences of one communication step, then
the matrix logarithm), reduced to the minimal realisation from the card's input to its output;
the ``linear_axis`` plant is linear already (:func:`bench.plants.linear.axis_ss`).  That is
sound for attitude records of moderate amplitude (the small-angle regime eq. 12-13 assume); the
time the linearisation takes is reported as ``linearize_s``.

Ports: the card's ``input`` / ``output`` name the plant's variables (``tau_x_cmd``, ``phi`` ...);
``--input/--output`` name the record's signals when they differ.  An absolute collective
command (``f_t_cmd``) becomes a fixed ``input_bias`` of minus the hover command (eq. 13), the
``linear_axis`` plant's ``delay`` a fixed ``input_delay``; ``height`` is -z.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from bench.errors import ConfigError
from bench.plants import lti
from bench.plants.linear import AXIS_INPUT, AXIS_OUTPUTS
from bench.plants.linearize import COORDS, INPUTS, linearize, siso_minimal
from bench.plants.quadrotor import resolve_vehicle


def linearize_card(card) -> tuple[lti.LinearModel, dict[str, float], dict]:
    """(linear model, fixed effects, info) of an fmu/python card."""
    t0 = time.perf_counter()
    p = dict(card.parameters)
    if card.kind == "python" and card.plant == "linear_axis":
        axis = p.get("axis", "roll")
        vehicle = resolve_vehicle(p.get("params"), p.get("overrides"))
        k = vehicle.axis_gain(axis)
        w = vehicle.motor_cutoff_rad_s
        motor = bool(p.get("motor", True))
        if motor:
            A, B = [[0, 1, 0], [0, 0, 1], [0, 0, -w]], [[0], [0], [k]]
        else:
            A, B = [[0, 1], [0, 0]], [[0], [k / w]]
        n = len(A)
        y_name, v_name = AXIS_OUTPUTS[axis]
        rows = {y_name: np.eye(n)[0], v_name: np.eye(n)[1]}
        if axis == "altitude":
            rows["height"] = -np.eye(n)[0]
        if card.input != AXIS_INPUT[axis]:
            raise ConfigError(f"model card {card.name!r}: linear_axis {axis} takes input "
                              f"{AXIS_INPUT[axis]!r}, got {card.input!r}")
        C = _rows(card, rows)
        model = lti.from_ss(A, B, C, np.zeros((C.shape[0], 1)), order=None)
        fixed = {}
        d = p.get("delay", False)
        if d:
            fixed["input_delay"] = float(vehicle.delay_s.model_dump()[axis] if d is True else d)
        if axis == "altitude":
            fixed["input_bias"] = -vehicle.hover_command
        source = f"linear_axis {axis} (eq. 28-31)"
    elif (card.kind == "python" and card.plant == "quadrotor") or card.kind == "fmu":
        if card.kind == "fmu":
            base = card._path.parent if card._path else None
            target = str((base / card.fmu) if base else Path(card.fmu))
        else:
            target = "python"
        lin = linearize(target, params=p.get("params"), overrides=p.get("overrides"))
        if card.input not in INPUTS:
            raise ConfigError(f"model card {card.name!r}: input {card.input!r}: expected one of "
                              f"{', '.join(INPUTS)}")
        rows = {c: np.eye(len(COORDS))[i] for i, c in enumerate(COORDS)}
        rows["height"] = -rows["z"]
        C = _rows(card, rows)
        b = lin.B[:, INPUTS.index(card.input)]
        if C.shape[0] == 1:
            Am, bm, cm = siso_minimal(lin.A, b, C[0])
            model = lti.from_ss(Am, bm.reshape(-1, 1), cm.reshape(1, -1), [[0.0]])
        else:
            model = lti.from_ss(lin.A, b.reshape(-1, 1), C, np.zeros((C.shape[0], 1)))
        fixed = {}
        if card.input == "f_t_cmd":
            fixed["input_bias"] = -resolve_vehicle(p.get("params"), p.get("overrides")).hover_command
        source = f"{lin.source} linearised at hover"
    else:
        raise ConfigError(f"model card {card.name!r}: diagnosis of {card.kind} plant "
                          f"{card.plant or card.fmu!r} is not implemented (it linearises the "
                          f"quadrotor and linear_axis plants); write a transfer_function card")
    return model, fixed, {"linearized_from": source, "linearize_s": time.perf_counter() - t0,
                          "states": model.n_states}


def _rows(card, rows: dict) -> np.ndarray:
    out = []
    for o in card.outputs:
        if o not in rows:
            raise ConfigError(f"model card {card.name!r}: output {o!r}: expected one of "
                              f"{', '.join(rows)}")
        out.append(rows[o])
    return np.vstack(out)
