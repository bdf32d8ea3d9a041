"""The quadrotor FMU's variable table, and the generator of its model descriptions and C header.

Usage: ``FMUBlock("plant", "bench:quadrotor.fmu", start=fmu_start("my_vehicle.yaml",
rig="roll"))`` (the FMU flown as the Python plant ``QuadrotorBlock(params=..., rig="roll")``).

One table (:func:`variables`) is the single source of the FMU's interface: it writes
``fmus/quadrotor/modelDescription.xml`` (FMI 2.0), ``modelDescription3.xml`` (FMI 3.0) and
``variables.h`` (value references and start values for ``model.c``), so names, value references
and defaults cannot drift apart.  Start values of the vehicle parameters come from
``fmus/quadrotor/params.yaml`` (the paper's vehicle), as docs/design.md requires.  The GUID is a UUID5
of the table, so it changes exactly when the interface or a default changes.

Regenerate after editing the table or params.yaml (a test fails while they are stale)::

    .venv/bin/python -m bench.plants.fmu_description
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path

from bench.errors import ConfigError, nearest
from bench.plants.quadrotor import DISTURBANCE_INPUTS, OUTPUTS
from bench.resources import shipped

FMU_DIR = shipped("fmus/quadrotor")

#: SI base-unit exponents (kg, m, s, rad) of every unit the FMU uses
UNITS = {
    "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2}, "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2},
}


@dataclass(frozen=True)
class Var:
    """One FMU variable (value reference = position in the table + 1; 0 is time)."""

    name: str
    causality: str  # parameter | calculatedParameter | input | output
    unit: str = "1"
    start: float | None = None
    description: str = ""


def variables(vehicle=None) -> list[Var]:
    """The FMU's variables in value-reference order (starting at 1).

    Parameters
    ----------
    vehicle : bench.vehicle.VehicleParams, optional
        Source of the parameter start values (default: fmus/quadrotor/params.yaml).
    """
    from bench.vehicle import load_vehicle

    v = vehicle if vehicle is not None else load_vehicle()
    hover = v.hover_command
    P = "parameter"
    out = [
        Var("mass_kg", P, "kg", v.mass_kg, "m, Sec. 3.1.1"),
        Var("arm_length_m", P, "m", v.arm_length_m, "r, Sec. 3.1.1"),
        Var("ixx_kg_m2", P, "kg.m2", v.ixx_kg_m2, "I_xx, Sec. 3.1.2"),
        Var("iyy_kg_m2", P, "kg.m2", v.iyy_kg_m2, "I_yy (= I_xx by symmetry)"),
        Var("izz_kg_m2", P, "kg.m2", v.izz_kg_m2, "I_zz, Sec. 3.1.2"),
        Var("thrust_gain_n", P, "N", v.thrust_gain_n, "b_T per motor per M_cmd, eq. (26)"),
        Var("drag_gain_nm", P, "N.m", v.drag_gain_nm, "b_d per motor per M_cmd, eq. (27)"),
        Var("motor_cutoff_rad_s", P, "rad/s", v.motor_cutoff_rad_s, "omega_m, eq. (26)"),
        Var("speed_gain_rad_s", P, "rad/s", v.speed_gain_rad_s,
            "b_omega, eq. (7); informational (b_T, b_d drive the dynamics)"),
        Var("thrust_coeff", P, "1", v.thrust_coeff,
            "K_T [N s2/rad2], eq. (5); informational"),
        Var("drag_coeff", P, "1", v.drag_coeff, "K_d [N m s2/rad2], eq. (6); informational"),
        Var("gravity_m_s2", P, "m/s2", v.gravity_m_s2, "g"),
        Var("rig", P, "1", 0.0, "0 free, 1 roll rig, 2 pitch rig, 3 yaw rig, 4 altitude only"),
        Var("input_mode", P, "1", 0.0, "0: f_t_cmd, tau_*_cmd (eq. 10); 1: m1_cmd..m4_cmd"),
        Var("x0", P, "m", 0.0, "initial north position"),
        Var("y0", P, "m", 0.0, "initial east position"),
        Var("z0", P, "m", 0.0, "initial down position"),
        Var("vx0", P, "m/s", 0.0, "initial north velocity"),
        Var("vy0", P, "m/s", 0.0, "initial east velocity"),
        Var("vz0", P, "m/s", 0.0, "initial down velocity"),
        Var("phi0", P, "rad", 0.0, "initial roll angle"),
        Var("theta0", P, "rad", 0.0, "initial pitch angle"),
        Var("psi0", P, "rad", 0.0, "initial yaw angle"),
        Var("p0", P, "rad/s", 0.0, "initial roll rate"),
        Var("q0", P, "rad/s", 0.0, "initial pitch rate"),
        Var("r0", P, "rad/s", 0.0, "initial yaw rate"),
        Var("motors_at_hover", P, "1", 1.0,
            "1: each motor starts at the hover thrust m g / 4 (eq. 13); 0: at thrust0_i"),
        *(Var(f"thrust0_{i}", P, "N", 0.0, f"initial thrust of motor {i} (motors_at_hover = 0)")
          for i in range(1, 5)),
        Var("hover_cmd", "calculatedParameter", "1", None, "m g / (4 b_T), eq. (13)"),
        Var("f_t_cmd", "input", "1", hover, "collective command (absolute, eq. 10)"),
        Var("tau_x_cmd", "input", "1", 0.0, "roll torque command"),
        Var("tau_y_cmd", "input", "1", 0.0, "pitch torque command"),
        Var("tau_z_cmd", "input", "1", 0.0, "yaw torque command"),
        *(Var(f"m{i}_cmd", "input", "1", hover, f"M_cmd of motor {i} (input_mode = 1)")
          for i in range(1, 5)),
        *(Var(p.name, "input", p.unit, p.default, p.description) for p in DISTURBANCE_INPUTS),
        *(Var(p.name, "output", p.unit, None, p.description) for p in OUTPUTS),
    ]
    return out


def guid(vars_: list[Var]) -> str:
    """The FMU's GUID: a UUID5 of every variable's name, causality, unit and start value."""
    key = "|".join(f"{v.name}:{v.causality}:{v.unit}:{v.start!r}" for v in vars_)
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "bench/quadrotor/" + key)) + "}"


def _num(x: float) -> str:
    return repr(float(x))


def _esc(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def _unit_defs(vars_) -> str:
    used = sorted({v.unit for v in vars_ if v.unit in UNITS})
    rows = []
    for u in used:
        exps = " ".join(f'{k}="{e}"' for k, e in UNITS[u].items())
        rows.append(f'    <Unit name="{u}"><BaseUnit {exps}/></Unit>')
    return "\n".join(rows)


def _attrs(v: Var) -> str:
    if v.causality == "parameter":
        return 'causality="parameter" variability="fixed" initial="exact"'
    if v.causality == "calculatedParameter":
        return 'causality="calculatedParameter" variability="fixed" initial="calculated"'
    if v.causality == "input":
        return 'causality="input" variability="continuous"'
    return 'causality="output" variability="continuous" initial="calculated"'


HEADER = "Nonlinear 6-DOF quadrotor of Hong et al. 2023, eq. (1)-(11) (bench plant)"


def model_description(version: int, vars_: list[Var] | None = None) -> str:
    """The modelDescription XML text for FMI ``version`` 2 or 3."""
    vars_ = vars_ if vars_ is not None else variables()
    g = guid(vars_)
    outputs = [i for i, v in enumerate(vars_, start=1) if v.causality == "output"]
    initial = [i for i, v in enumerate(vars_, start=1) if v.causality in ("output", "calculatedParameter")]
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- generated by bench/plants/fmu_description.py; do not edit by hand -->",
             "<fmiModelDescription"]
    if version == 2:
        lines += ['  fmiVersion="2.0"', '  modelName="quadrotor"', f'  guid="{g}"',
                  f'  description="{HEADER}"', '  generationTool="bench fmus/common"',
                  '  variableNamingConvention="flat"', '  numberOfEventIndicators="0">',
                  '  <CoSimulation', '    modelIdentifier="quadrotor"',
                  '    canHandleVariableCommunicationStepSize="true"',
                  '    canGetAndSetFMUstate="true"', '    canSerializeFMUstate="true"/>']
    else:
        lines += ['  fmiVersion="3.0"', '  modelName="quadrotor"', f'  instantiationToken="{g}"',
                  f'  description="{HEADER}"', '  generationTool="bench fmus/common"',
                  '  variableNamingConvention="flat">',
                  '  <CoSimulation', '    modelIdentifier="quadrotor"',
                  '    canHandleVariableCommunicationStepSize="true"',
                  '    canGetAndSetFMUState="true"', '    canSerializeFMUState="true"',
                  '    hasEventMode="false"/>']
    lines += ["  <UnitDefinitions>", _unit_defs(vars_), "  </UnitDefinitions>",
              '  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>',
              "  <ModelVariables>"]
    if version == 3:
        lines.append('    <Float64 name="time" valueReference="0" causality="independent" '
                     'variability="continuous" description="simulation time"/>')
    for i, v in enumerate(vars_, start=1):
        unit = f' unit="{v.unit}"' if v.unit in UNITS else ""
        start = f' start="{_num(v.start)}"' if v.start is not None else ""
        desc = f' description="{_esc(v.description)}"' if v.description else ""
        if version == 2:
            lines.append(f'    <!-- index {i} --><ScalarVariable name="{v.name}" valueReference="{i}" '
                         f'{_attrs(v)}{desc}><Real{unit}{start}/></ScalarVariable>')
        else:
            lines.append(f'    <Float64 name="{v.name}" valueReference="{i}" {_attrs(v)}{unit}'
                         f'{start}{desc}/>')
    lines.append("  </ModelVariables>")
    # outputs have no direct feedthrough: they are computed at the end of each step with the
    # inputs held over it (see model.c); at initialisation they depend on everything
    lines.append("  <ModelStructure>")
    if version == 2:
        lines.append("    <Outputs>")
        lines += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
        lines += ["    </Outputs>", "    <InitialUnknowns>"]
        lines += [f'      <Unknown index="{i}"/>' for i in initial]
        lines.append("    </InitialUnknowns>")
    else:
        lines += [f'    <Output valueReference="{i}" dependencies=""/>' for i in outputs]
        lines += [f'    <InitialUnknown valueReference="{i}"/>' for i in initial]
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def c_header(vars_: list[Var] | None = None) -> str:
    """``variables.h``: value-reference enum and start values for model.c."""
    vars_ = vars_ if vars_ is not None else variables()
    inputs = [v for v in vars_ if v.causality == "input"]
    lines = ["/* generated by bench/plants/fmu_description.py; do not edit by hand */",
             "#ifndef QUADROTOR_VARIABLES_H", "#define QUADROTOR_VARIABLES_H", "",
             "/* value references (0 is time) */", "enum {"]
    for i, v in enumerate(vars_, start=1):
        lines.append(f"    VR_{v.name.upper()} = {i},")
    lines += [
        "    /* internal (not in the model description): inputs latched at the end of the last",
        "       step, the time they were latched at, and the start time */",
        f"    VR_LATCHED = {len(vars_) + 1},",
        f"    VR_LATCH_T = VR_LATCHED + {len(inputs)},",
        "    VR_T_START,",
        "    N_REALS",
        "};", "",
        f"#define N_INPUTS {len(inputs)}",
        f"#define VR_FIRST_INPUT VR_{inputs[0].name.upper()}", "",
        "/* start values by value reference (outputs and internals 0) */",
        "static const double START[N_REALS] = {",
        "    0.0, /* time */"]
    for v in vars_:
        value = _num(v.start) if v.start is not None else "0.0"
        lines.append(f"    {value}, /* {v.name} */")
    lines += ["};", "", "#endif", ""]
    return "\n".join(lines)


def generated_files() -> dict[Path, str]:
    """Path -> text of every generated file."""
    vars_ = variables()
    return {FMU_DIR / "modelDescription.xml": model_description(2, vars_),
            FMU_DIR / "modelDescription3.xml": model_description(3, vars_),
            FMU_DIR / "variables.h": c_header(vars_)}


def main() -> None:
    """Write every generated file (``python -m bench.plants.fmu_description``)."""
    for path, text in generated_files().items():
        path.write_text(text, encoding="utf-8")
        print(path)


if __name__ == "__main__":  # pragma: no cover
    main()


def fmu_start(vehicle=None, *, rig: str = "free", input_mode: str = "commands", **initial) -> dict:
    """Start values that make the FMU the plant ``QuadrotorBlock(params=vehicle, rig=rig, ...)``.

    The vehicle parameters go in by name; ``rig``/``input_mode`` as their codes; the inputs
    ``f_t_cmd`` and ``m1_cmd``..``m4_cmd`` start at the hover command of *this* vehicle (eq. 13),
    because an FMU's input start value is fixed in its model description (params.yaml's hover)
    and an unconnected input keeps it.  ``initial`` takes the initial-state parameters
    (``phi0=0.1``, ``thrust0=[...]`` -> ``motors_at_hover = 0`` and ``thrust0_i``).

    Parameters
    ----------
    vehicle : VehicleParams or path, optional
        Default the paper's vehicle.

    Returns
    -------
    dict
        Variable name -> value, for :class:`bench.blocks.fmu.FMUBlock` ``start=``.
    """
    from bench.plants.quadrotor import INPUT_MODES, RIGS, resolve_vehicle

    v = resolve_vehicle(vehicle)
    if rig not in RIGS:
        raise ConfigError(f"rig: expected one of {', '.join(RIGS)}, got {rig!r}")
    if input_mode not in INPUT_MODES:
        raise ConfigError(f"input_mode: expected one of {', '.join(INPUT_MODES)}, got {input_mode!r}")
    start = {k: float(val) for k, val in v.model_dump().items() if k != "delay_s"}
    start["rig"] = float(RIGS[rig])
    start["input_mode"] = float(INPUT_MODES[input_mode])
    hover = v.hover_command
    start["f_t_cmd"] = hover
    for i in range(1, 5):
        start[f"m{i}_cmd"] = hover
    thrust0 = initial.pop("thrust0", None)
    if thrust0 is not None:
        values = [float(thrust0)] * 4 if isinstance(thrust0, (int, float)) else [float(t) for t in thrust0]
        if len(values) != 4:
            raise ConfigError(f"thrust0: expected one number or 4 numbers [N], got {thrust0!r}")
        start["motors_at_hover"] = 0.0
        for i, t in enumerate(values, start=1):
            start[f"thrust0_{i}"] = t
    names = {var.name for var in variables(v) if var.causality == "parameter"}
    for key, value in initial.items():
        if key not in names:
            raise ConfigError(f"unknown quadrotor FMU parameter {key!r}{nearest(key, names)}")
        start[key] = float(value)
    return start
