"""Model cards: the plant model a diagnosis starts from (and an augmented one it writes).

A card is YAML (``bench schema model`` writes its JSON Schema from :class:`ModelCard`)::

    kind: transfer_function        # or state_space | fmu | python
    name: roll_axis
    input: u                       # record column / port of the command
    output: roll                   # record column / port of the measurement
    num: [2687.0]                  # continuous time, descending powers of s (paper eq. 28)
    den: [1.0, 15.36, 0.0, 0.0]
    effects:                       # an augmented card (written by `bench diagnose -o`)
      - name: input_delay
        parameters: {delay_s: 0.06}

``state_space`` takes ``A, B, C, D`` (single input; ``output`` may list one name per row of C).
``fmu`` names an FMU file (relative to the card) and ``python`` a registered plant kind
(``bench.cosim.registry``), each with ``parameters`` and the ``input``/``output`` variables.

:func:`card_block` turns a card into a bench :class:`~bench.cosim.block.Block`, so test cases
can use a card as their plant.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, field_validator, model_validator

from bench.cosim.registry import make_block
from bench.errors import ConfigError
from bench.plants import lti
from bench.plants.card_block import CardBlock
from bench.plants.effects import CATALOGUE, effect_keys
from bench.plants.vehicle_block import VehicleBlock
from bench.plants.vehicle_model import AXES, COMMAND_PORTS, MOTOR_PORTS, OUTPUTS
from bench.vehicle import load_vehicle
from bench.yamlio import bounded, load_yaml, validate

#: a model coefficient: finite, |x| <= 1e12 (range-checked at load; tiny values are round-off
#: of a linearisation and stay)
Coef = bounded(-1e12, 1e12)

EffectName = Literal["input_delay", "actuator_lag", "saturation", "rate_limit", "deadzone",
                     "input_bias", "gain_error", "viscous_damping", "sensor_lag",
                     "coulomb_friction", "backlash", "quantization", "pole_error",
                     # vehicle level, on vehicle cards
                     "motor_efficiency", "cg_offset", "imu_rotation", "gyro_bias", "accel_bias",
                     "thrust_drift", "rotational_drag", "motor_lag"]

#: values a selector key takes
SELECTORS = {"motor": (1, 2, 3, 4), "axis": AXES, "output": OUTPUTS}
_NONNEGATIVE = ("input_delay", "deadzone", "backlash", "quantization", "viscous_damping",
                "coulomb_friction")
_POSITIVE = ("actuator_lag", "sensor_lag", "saturation", "rate_limit", "gain_error", "pole_error",
             "motor_lag")


class EffectSpec(BaseModel):
    """One effect of an augmented card (the single-axis names and parameter keys; on a vehicle
    card also the vehicle-level effects and an ``axis``/``output``/``motor`` key)."""

    model_config = ConfigDict(extra="forbid")

    name: EffectName
    parameters: dict[str, int | bounded(-1e9, 1e9) | str] = Field(
        description="the effect's parameter keys (and its axis, output or motor)")
    delta_bic: float | None = Field(None, description="support found by the diagnosis (info)")

    @model_validator(mode="after")
    def _keys(self):
        allowed = effect_keys(self.name)
        got = set(self.parameters)
        if got not in allowed:
            want = " or ".join("{" + ", ".join(sorted(a)) + "}" for a in allowed)
            raise ValueError(f"effect {self.name!r} takes parameters {want}, "
                             f"got {{{', '.join(sorted(got))}}}")
        for key, v in self.parameters.items():
            if key == "output":  # the card checks it names one of its outputs
                if not isinstance(v, str) or not v:
                    raise ValueError(f"effect {self.name!r}: output must be an output name, got {v!r}")
                continue
            if key in SELECTORS:
                ok = SELECTORS[key]
                if key == "motor" and isinstance(v, float) and v.is_integer():
                    v = self.parameters[key] = int(v)
                if v not in ok:
                    raise ValueError(f"effect {self.name!r}: {key} must be one of "
                                     f"{', '.join(map(str, ok))}, got {v!r}")
                continue
            if isinstance(v, str):
                raise ValueError(f"effect {self.name!r}: {key} must be a number, got {v!r}")
            if self.name == "input_delay" and v > 10.0:
                raise ValueError(f"effect 'input_delay': delay_s must be <= 10 s, got {v:g}")
            if self.name in _NONNEGATIVE and v < 0:
                raise ValueError(f"effect {self.name!r}: {key} must be >= 0, got {v}")
            if self.name in _POSITIVE and not v > 0:
                raise ValueError(f"effect {self.name!r}: {key} must be > 0, got {v}")
            if self.name == "motor_efficiency" and not v > 0:
                raise ValueError(f"effect {self.name!r}: {key} must be > 0, got {v}")
            if self.name == "rotational_drag" and v < 0:
                raise ValueError(f"effect {self.name!r}: {key} must be >= 0, got {v}")
        return self

    @property
    def value(self) -> float:
        """The single numeric parameter of a single-axis effect."""
        return next(v for k, v in self.parameters.items() if k not in SELECTORS)

    @property
    def selector(self) -> tuple[str, str | int] | None:
        """(``axis`` | ``output`` | ``motor``, its value) or None."""
        for k in SELECTORS:
            if k in self.parameters:
                return k, self.parameters[k]
        return None

    @property
    def numbers(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.parameters.items() if k not in SELECTORS}


class SensorSpec(BaseModel):
    """What the user knows about one sensor output of a vehicle card."""

    model_config = ConfigDict(extra="forbid")

    quantization: bounded(0, 10.0, low_open=True) | None = Field(
        None, description="output step (BNO055 degree mode: 1/16 deg = 0.0010908 rad)")
    rate_hz: bounded(0, 1e5, "Hz", low_open=True) | None = Field(
        None, description="the sensor's own update rate; held between updates (BNO055 fusion: "
                          "100 Hz)")
    cutoff_rad_s: bounded(0, 1e6, "rad/s", low_open=True) | None = Field(
        None, description="known first-order sensor lag")


class ModelCard(BaseModel):
    """A plant model card (transfer function, state space, FMU or Python plant)."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal["transfer_function", "state_space", "fmu", "python", "vehicle"]
    name: str = "model"
    description: str = ""
    input: str | list[str] | None = Field(None, description=(
        "input signal: record column (or TOPIC:FIELD) and port name; vehicle: the command ports "
        "logged (some of f_t_cmd, tau_x_cmd, tau_y_cmd, tau_z_cmd; default all four; the others "
        "are hover and zero) or m1_cmd..m4_cmd"))
    output: str | list[str] = Field(description="output signal(s), one per row of C; vehicle: "
                                                "sensor outputs (phi theta psi p q r acc_x acc_y "
                                                "acc_z height)")
    num: list[Coef] | None = Field(None, max_length=21,
                                  description="transfer_function: numerator, descending s")
    den: list[Coef] | None = Field(None, max_length=21,
                                  description="transfer_function: denominator, descending s")
    A: list[list[Coef]] | None = Field(None, max_length=20)
    B: list[list[Coef]] | list[Coef] | None = None
    C: list[list[Coef]] | list[Coef] | None = None
    D: list[list[Coef]] | list[Coef] | Coef | None = None
    output_order: int | None = Field(None, ge=0, le=2, description=(
        "integrations between angular acceleration and the output (2: angle, 1: rate); "
        "default: the number of poles at s = 0, at most 2"))
    fmu: str | None = Field(None, description="fmu: path of the .fmu (relative to the card)")
    plant: str | None = Field(None, description="python: registered plant kind, e.g. quadrotor")
    parameters: dict[str, Any] = Field(default_factory=dict, description="fmu/python parameters")
    step_s: bounded(1e-6, 1.0, "s") | None = Field(None, description="fmu/python: simulation "
                                                                     "step [s]")
    vehicle: str | None = Field(None, description="vehicle: vehicle parameter file (relative "
                                                  "to the card; default the paper's)")
    overrides: dict[str, bounded(-1e9, 1e9) | dict[str, bounded(-1e9, 1e9)]] = Field(
        default_factory=dict, description="vehicle: vehicle parameters to change (delay_s per axis...)")
    rig: Literal["free", "roll", "pitch", "yaw", "altitude"] = Field(
        "free", description="vehicle: free flight or a single-axis test rig (paper Fig. 31)")
    signals: dict[str, str] = Field(default_factory=dict, description=(
        "vehicle: record column of a port or output whose name differs (port: column)"))
    sensors: dict[str, SensorSpec] = Field(default_factory=dict, description=(
        "vehicle: what is known about each sensor output (quantisation, update rate, lag)"))
    effects: list[EffectSpec] = Field(default_factory=list)
    source: str | None = Field(None, description="provenance (written by bench diagnose)")

    _path: Path | None = PrivateAttr(None)

    @field_validator("effects")
    @classmethod
    def _pole_to_move(cls, v, info):
        """``pole_error`` moves the slowest stable real pole: the model must have one."""
        d = info.data
        if not any(e.name == "pole_error" for e in v) or d.get("kind") not in ("transfer_function",
                                                                             "state_space"):
            return v
        try:
            if d["kind"] == "transfer_function":
                m = lti.from_tf(d["num"], d["den"])
            else:
                m = lti.from_ss(d["A"], d["B"], d["C"], d.get("D") or 0.0)
        except (KeyError, TypeError, ValueError, ConfigError):
            return v  # the model itself is wrong: reported by its own fields / _per_kind
        if lti.nominal_pole(m) is None:
            raise ValueError("effect 'pole_error' moves the model's slowest stable real pole, "
                             "and this single-output model has none")
        return v

    @field_validator("B", "C")
    @classmethod
    def _matrix(cls, v):
        if v is not None and v and not isinstance(v[0], list):
            return [v]
        return v

    @model_validator(mode="after")
    def _per_kind(self):
        need = {"transfer_function": ("num", "den", "input"), "state_space": ("A", "B", "C", "input"),
                "fmu": ("fmu", "input"), "python": ("plant", "input"), "vehicle": ()}[self.kind]
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ValueError(f"kind {self.kind!r} needs {', '.join(missing)}")
        if self.kind == "vehicle":
            return self._vehicle_checks()
        if not isinstance(self.input, str):
            raise ValueError(f"kind {self.kind!r} has one input, got {self.input!r}")
        for e in self.effects:
            if e.name == "quantization" and e.selector and e.selector[0] == "output":
                if e.selector[1] not in self.outputs:  # the device rounds one of this card's outputs
                    raise ValueError(f"effect 'quantization': output {e.selector[1]!r} is not an "
                                     f"output of this card ({', '.join(self.outputs)})")
                continue
            if e.selector is not None or e.name not in CATALOGUE:
                raise ValueError(f"effect {e.name!r} with {e.selector[0] if e.selector else 'vehicle'} "
                                 f"parameters belongs on a vehicle card (kind: vehicle)")
        if self.kind == "transfer_function":
            if not any(self.den):
                raise ValueError("den must have a non-zero coefficient")
            lead = next(c for c in self.den if c != 0)
            if abs(lead) < 1e-12:  # the model is normalised by it: 1e-300 would overflow
                raise ValueError(f"den: expected a leading coefficient of magnitude >= 1e-12, "
                                 f"got {lead:g}")
            if isinstance(self.output, list) and len(self.output) != 1:
                raise ValueError("a transfer function has one output")
        if self.kind == "state_space":
            n = len(self.A)
            if any(len(r) != n for r in self.A):
                raise ValueError(f"A must be square, got rows of {[len(r) for r in self.A]}")
            B = self.B
            if len(B) != n:  # a row vector written for a single input
                if len(B) == 1 and len(B[0]) == n:
                    self.B = [[b] for b in B[0]]
                else:
                    raise ValueError(f"B must have {n} rows (one input), got {len(B)}")
            if any(len(r) != 1 for r in self.B):
                raise ValueError("B must have one column (single input)")
            if any(len(r) != n for r in self.C):
                raise ValueError(f"C rows must have {n} entries")
            if len(self.C) != len(self.outputs):
                raise ValueError(f"C has {len(self.C)} rows but {len(self.outputs)} output names")
        names = [e.name for e in self.effects]
        if len(set(names)) != len(names):
            raise ValueError("each effect may appear once")
        return self

    def column(self, port: str) -> str:
        """Record column of a vehicle card's port or output."""
        return self.signals.get(port, port)

    def vehicle_params(self):
        """The vehicle (file + overrides) of a vehicle card."""
        path = None
        if self.vehicle:
            path = Path(self.vehicle)
            if not path.is_absolute() and self._path is not None:
                path = self._path.parent / path
        return load_vehicle(path, self.overrides)

    def _vehicle_checks(self):
        inputs = self.inputs
        # a test stand logs only its axis's commands: any of the four (the others are the
        # hover collective and zero torques), or all four motor commands
        if inputs != list(MOTOR_PORTS) and (not inputs or any(p not in COMMAND_PORTS for p in inputs)
                                            or len(set(inputs)) != len(inputs)):
            raise ValueError(f"a vehicle card's input is some of [{', '.join(COMMAND_PORTS)}] or "
                             f"[{', '.join(MOTOR_PORTS)}], got {self.input!r}")
        bad = [o for o in self.outputs if o not in OUTPUTS]
        if bad:
            raise ValueError(f"vehicle output {bad[0]!r}: expected some of {', '.join(OUTPUTS)}")
        bad = [o for o in self.sensors if o not in OUTPUTS]
        if bad:
            raise ValueError(f"sensors: {bad[0]!r} is not a sensor output ({', '.join(OUTPUTS)})")
        seen = set()
        for e in self.effects:
            key = (e.name, e.selector)
            if key in seen:
                raise ValueError(f"effect {e.name!r} {e.selector or ''} appears twice")
            seen.add(key)
            if e.name in CATALOGUE and e.selector is None:
                raise ValueError(f"effect {e.name!r} on a vehicle card needs an axis (or, for "
                                 f"quantization and sensor_lag, an output)")
            if e.selector and e.selector[0] == "output" and e.selector[1] not in OUTPUTS:
                raise ValueError(f"effect {e.name!r}: output {e.selector[1]!r} is not a sensor "
                                 f"output ({', '.join(OUTPUTS)})")
        return self

    @property
    def inputs(self) -> list[str]:
        """Input ports (a vehicle card's default: the four commands)."""
        if self.input is None:
            return list(COMMAND_PORTS)
        return [self.input] if isinstance(self.input, str) else list(self.input)

    @property
    def outputs(self) -> list[str]:
        return list(self.output) if isinstance(self.output, list) else [self.output]

    @property
    def effect_values(self) -> dict[str, float]:
        """Single-axis effects on the input or plant ``{name: value}`` (not the output-side
        ``quantization {output, step}``, see :attr:`output_steps`)."""
        return {e.name: e.value for e in self.effects if e.selector is None}

    @property
    def output_steps(self) -> dict[str, float]:
        """``{output: step}`` of the outputs the device rounds (``quantization {output, step}``)."""
        return {e.parameters["output"]: float(e.parameters["step"]) for e in self.effects
                if e.name == "quantization" and e.selector and e.selector[0] == "output"}

    def linear_model(self):
        """The nominal continuous model (without ``effects``) for tf/ss cards."""
        if self.kind == "transfer_function":
            return lti.from_tf(self.num, self.den, order=self.output_order)
        if self.kind == "state_space":
            p = len(self.C)
            D = self.D if self.D is not None else [[0.0]] * p
            D = np.reshape(np.asarray(D, float), (p, 1)) if np.size(D) == p else np.zeros((p, 1))
            return lti.from_ss(self.A, self.B, self.C, D, order=self.output_order)
        raise ConfigError(f"model card {self.name!r}: kind {self.kind!r} has no linear form")

    def to_yaml_dict(self) -> dict:
        d = self.model_dump(exclude_none=True, exclude_defaults=False)
        if not d.get("effects"):
            d.pop("effects", None)
        if not d.get("parameters"):
            d.pop("parameters", None)
        if not d.get("description"):
            d.pop("description", None)
        for e in d.get("effects", []):
            if e.get("delta_bic") is None:
                e.pop("delta_bic", None)
        return d


def load_card(path: str | Path) -> ModelCard:
    """Read and validate a model card YAML (every problem with its file:line)."""
    p = Path(path)
    data = load_yaml(p)
    card = validate(ModelCard, data, source=str(p))
    card._path = p
    return card


def write_card(card: ModelCard, path: str | Path) -> Path:
    """Write ``card`` as YAML (round-trips through :func:`load_card`)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(yaml.safe_dump(card.to_yaml_dict(), sort_keys=False, default_flow_style=None),
                 encoding="utf-8")
    return p


def card_block(name: str, card_or_path: ModelCard | str | Path, *, rig: str | None = None):
    """A bench Block that simulates the card (with its effects) at the master step.

    transfer_function / state_space cards become a :class:`~bench.plants.card_block.CardBlock`,
    vehicle cards a :class:`~bench.plants.vehicle_block.VehicleBlock` (on ``rig`` when given);
    fmu / python cards build the named plant block (effects on those are not supported yet).
    """
    card = card_or_path if isinstance(card_or_path, ModelCard) else load_card(card_or_path)
    if card.kind in ("transfer_function", "state_space"):
        try:
            return CardBlock(name, card)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            if isinstance(exc, ConfigError):
                raise
            # a card that validates but has no usable model (ragged D, a gain without poles and
            # an effect on its state, ...): one line, not a traceback
            where = f"{card._path}: " if card._path else ""
            raise ConfigError(f"{where}model card {card.name!r}: cannot build its {card.kind} "
                              f"model: {' '.join(str(exc).split())[:160]}") from None
    if card.kind == "vehicle":  # a case flies it on its own rig (a roll case: the roll rig)
        return VehicleBlock(name, card if rig is None else card.model_copy(update={"rig": rig}))
    if card.effects:
        raise ConfigError(f"model card {card.name!r}: effects on {card.kind} cards cannot be "
                          f"simulated as a block yet; use a transfer_function/state_space card")
    params = dict(card.parameters)
    if card.kind == "fmu":
        base = card._path.parent if card._path else Path(".")
        params.setdefault("path", str((base / card.fmu).resolve()))
        return make_block("fmu", name, params)
    return make_block(card.plant, name, params)
