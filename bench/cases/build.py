"""Turn a validated :class:`~bench.cases.schema.Case` into a :class:`~bench.cosim.system.System`.

Usage: ``built = build_case(load_case(path), path)``; ``Master(built.system).run(case.duration_s)``
(what :func:`bench.cases.runner.run_case` does).

One attitude/altitude loop (paper Fig. 7 and 8)::

    ref ─▶ controller ─cmd─▶ delay ─▶ plant.<cmd port>
              ▲     ▲                    │
              │     └── estimator ◀──────┤ (sensor_angle, sensor_rate: plant outputs + noise)
              └──────────────────────────┘

The controller's and estimator's inputs are wired *by name*: ``ref`` from the reference, ``cmd``
(estimator only) from the delayed command (what the plant receives; ``estimator_input: undelayed``
feeds the controller's raw output instead, kept to show what goes wrong), and every other input
from the estimator output of the same name when there is an estimator, else from the measured
signal of that name.  Position cases add the position controller as an outer loop whose
``roll_ref``/``pitch_ref`` outputs drive the inner roll and pitch loops (and an altitude hold
when ``inner`` names one).

Block names (they become MCAP topics): ``ref``, ``controller``, ``estimator``, ``delay``,
``sensor_<signal>``, ``plant``; inner loops of a position case get an ``_<axis>`` suffix.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from bench.cases.schema import Case, PlantSpec, resolve
from bench.cases.stimulus import Schedule, StepEvent, reference_changes
from bench.cosim.registry import make_block
from bench.cosim.system import System
from bench.errors import ConfigError
from bench.vehicle import VehicleParams, load_vehicle

#: per axis: plant command input, measured signals (name -> plant output), spec row, rig
AXES = {
    "roll": {"cmd": "tau_x_cmd", "angle": "phi", "rate": "p", "rig": "roll", "spec": "roll", "y": "phi"},
    "pitch": {"cmd": "tau_y_cmd", "angle": "theta", "rate": "q", "rig": "pitch", "spec": "pitch",
              "y": "theta"},
    "yaw": {"cmd": "tau_z_cmd", "angle": "psi", "rate": "r", "rig": "yaw", "spec": "yaw", "y": "psi"},
    "altitude": {"cmd": "f_t_cmd", "height": "height", "rig": "altitude", "spec": "height", "y": "height"},
}


@dataclass
class Built:
    """A case's system plus what the runner needs to measure it."""

    system: System
    vehicle: VehicleParams
    events: list[StepEvent]
    #: signal name -> (``block.port`` of the true response, ``block.port`` of the command, u_ref)
    measured: dict[str, tuple[str, str, float]] = field(default_factory=dict)
    command_limit: float | None = None
    attachments: dict[str, Path] = field(default_factory=dict)
    fmu_guid: str | None = None


def plant_block(spec: PlantSpec, *, case_file: str | Path, axis: str, name: str = "plant"):
    """Build the plant block of a case (FMU, Python plant or model card)."""
    rig = spec.rig or ("free" if axis == "position" else AXES[axis]["rig"])
    params = str(resolve(spec.params, case_file)) if spec.params else None
    if spec.fmu:
        from bench.blocks.fmu_build import SHIPPED_PREFIX, ensure_fmu
        from bench.plants.fmu_description import fmu_start

        shipped = spec.fmu.startswith(SHIPPED_PREFIX)  # bench:quadrotor.fmu, built in the cache
        fmu = ensure_fmu(spec.fmu if shipped else resolve(spec.fmu, case_file))
        vehicle = load_vehicle(params, spec.overrides)
        block = make_block("fmu", name, {"path": str(fmu), "start": fmu_start(vehicle, rig=rig)})
        block.output_groups = _quadrotor_groups(block)
        return block, vehicle
    if spec.python == "quadrotor":
        block = make_block("quadrotor", name, {"params": params, "overrides": dict(spec.overrides),
                                               "rig": rig})
        return block, load_vehicle(params, spec.overrides)
    if spec.python == "linear_axis":
        if axis == "position":
            raise ConfigError("plant python: linear_axis flies one axis; a position case needs the quadrotor")
        block = make_block("linear_axis", name, {"axis": axis, "params": params,
                                                 "overrides": dict(spec.overrides), "motor": spec.motor})
        return block, load_vehicle(params, spec.overrides)
    from bench.plants.cards import card_block

    block = card_block(name, resolve(spec.card, case_file), rig=rig)
    vehicle = getattr(block, "vehicle", None)  # a vehicle card carries its vehicle (and delays)
    if vehicle is not None and (spec.params or spec.overrides):
        raise ConfigError(f"plant card {spec.card}: a vehicle card carries its own vehicle file "
                          f"and overrides; remove params/overrides from the case")
    return block, vehicle or load_vehicle(params, spec.overrides)


def _quadrotor_groups(block) -> dict:
    """The Python quadrotor's topic groups, for an FMU with the same output names."""
    from bench.plants.quadrotor import QuadrotorBlock

    names = {p.name for p in block.outputs}
    return {g: tuple(p for p in ports if p in names)
            for g, ports in QuadrotorBlock.output_groups.items() if any(p in names for p in ports)}


class _Loop:
    """Builds one controlled axis into a system (shared by single-axis and position cases)."""

    def __init__(self, case: Case, case_file, system: System, vehicle: VehicleParams, plant,
                 plant_name: str, seed_base: int):
        self.case, self.case_file, self.s, self.v = case, case_file, system, vehicle
        self.plant, self.plant_name, self.seed = plant, plant_name, seed_base
        self.plant_outputs = {p.name for p in plant.outputs}
        self.sensors: dict[str, str] = {}

    def measured(self, axis: str, signal: str, suffix: str) -> str:
        """``block.port`` of a measured (noisy, sampled) signal of ``axis``; built on first use."""
        key = f"{signal}{suffix}"
        if key in self.sensors:
            return self.sensors[key]
        ax = AXES.get(axis, {})
        case = self.case
        if signal in ax:
            src = f"{self.plant_name}.{ax[signal]}"
        elif signal == "acc" and axis == "altitude":
            src = self._vertical_acc(suffix)
        elif signal == "climb_rate":
            src = self._climb_rate(suffix)
        elif signal in ("x", "y") and signal in self.plant_outputs:
            src = f"{self.plant_name}.{signal}"
        else:
            raise ConfigError(f"{self.case_file}: axis {axis!r} has no measured signal {signal!r} "
                              f"(the controller or estimator asks for it)")
        noise = case.sensors.noise.get(signal)
        name = f"sensor_{key}"
        # one seed per sensor, fixed by the order sensors are built: same case + seed, same noise
        params = {"seed": case.sensors.seed + self.seed + len(self.sensors),
                  "sigma": noise.std if noise is not None else 0.0}
        self.s.add(make_block("noise", name, params), rate_hz=case.sensors.rate_hz)
        self.s.connect(src, f"{name}.u")
        self.sensors[key] = f"{name}.y"
        return self.sensors[key]

    def _vertical_acc(self, suffix: str) -> str:
        """Upward acceleration from the accelerometer's body z (level flight): -(acc_z + g)."""
        name = f"acc_up{suffix}"
        self.s.add(make_block("constant", f"gravity{suffix}", {"value": self.v.gravity_m_s2, "unit": "m/s2"}))
        self.s.add(make_block("sum", name, {"signs": "--"}))
        self.s.connect(f"{self.plant_name}.acc_z", f"{name}.u1")
        self.s.connect(f"gravity{suffix}.y", f"{name}.u2")
        return f"{name}.y"

    def _climb_rate(self, suffix: str) -> str:
        name = f"climb{suffix}"
        self.s.add(make_block("gain", name, {"k": -1.0}))
        self.s.connect(f"{self.plant_name}.vz", f"{name}.u")
        return f"{name}.y"

    def build(self, axis: str, controller_file: str, ref: str, *, suffix: str = "",
              delay_s: float | None = None) -> str:
        """Add controller, estimator, delay and sensors for ``axis``; return the command address."""
        from bench.control.loader import controller_block, estimator_block, load_controller

        s, case = self.s, self.case
        cfile = str(resolve(controller_file, self.case_file))
        designed_for = load_controller(cfile).axis
        if designed_for != axis:
            raise ConfigError(f"{self.case_file}: controller {controller_file} is designed for the "
                              f"{designed_for} axis, but it is asked to fly {axis}")
        ctrl = controller_block(f"controller{suffix}", cfile)
        s.add(ctrl, rate_hz=_rate(ctrl))
        est = estimator_block(f"estimator{suffix}", cfile) if case.estimator else None
        if delay_s is None:
            delay_s = self.v.delay_s.model_dump()[axis] if case.delay_s == "paper" else float(case.delay_s)
        cmd_port = AXES[axis]["cmd"]
        delay = f"delay{suffix}"
        s.add(make_block("delay", delay, {"delay_s": delay_s}))
        s.connect(f"controller{suffix}.cmd", f"{delay}.u")
        s.connect(f"{delay}.y", f"{self.plant_name}.{cmd_port}")
        if est is not None:
            s.add(est, rate_hz=_rate(est))
            for p in est.inputs:
                if p.name == "cmd":
                    src = f"{delay}.y" if case.estimator_input == "delayed" else f"controller{suffix}.cmd"
                    s.connect(src, f"estimator{suffix}.cmd")
                else:
                    s.connect(self.measured(axis, p.name, suffix), f"estimator{suffix}.{p.name}")
        est_out = {p.name for p in est.outputs} if est is not None else set()
        for p in ctrl.inputs:
            if p.name == "ref":
                s.connect(ref, f"controller{suffix}.ref")
            elif p.name in est_out:
                s.connect(f"estimator{suffix}.{p.name}", f"controller{suffix}.{p.name}")
            else:
                s.connect(self.measured(axis, p.name, suffix), f"controller{suffix}.{p.name}")
        return f"controller{suffix}.cmd"


def _rate(block) -> float | None:
    return getattr(block, "rate_hz", None)


def build_case(case: Case, case_file: str | Path, *, plant_override=None, delay_override: float | None = None,
               plant_spec: PlantSpec | None = None) -> Built:
    """Build the system of ``case`` (see :func:`_build_case`); errors name the case file."""
    from bench.errors import BenchError, ValidationErrors

    try:
        return _build_case(case, case_file, plant_override=plant_override,
                           delay_override=delay_override, plant_spec=plant_spec)
    except ValidationErrors as exc:  # e.g. a card's problems: each names the card's file:line
        if str(case_file) in str(exc):
            raise
        raise ValidationErrors([f"{case_file}: {p}" for p in exc.problems],
                               what=str(case_file)) from exc
    except BenchError as exc:
        if str(case_file) in str(exc):
            raise
        raise type(exc)(f"{case_file}: {exc}") from exc


def _build_case(case: Case, case_file: str | Path, *, plant_override=None,
                delay_override: float | None = None, plant_spec: PlantSpec | None = None) -> Built:
    """Build the system of ``case``.

    Parameters
    ----------
    plant_override : Block, optional
        Use this block as the plant (HIL bridge, a variant); it must be named ``plant``.
    delay_override : float, optional
        Command-path delay [s] for every loop (variants).
    plant_spec : PlantSpec, optional
        Build this plant instead of the case's (variants).
    """
    s = System(step_s=case.step_s)
    if plant_override is not None:
        plant = plant_override
        vehicle = load_vehicle(resolve(case.plant.params, case_file) if case.plant.params else None,
                               case.plant.overrides)
    else:
        plant, vehicle = plant_block(plant_spec or case.plant, case_file=case_file, axis=case.axis)
    s.add(plant)
    changes, events = reference_changes(case.stimulus, case.duration_s, position=case.axis == "position")
    loop = _Loop(case, case_file, s, vehicle, plant, "plant", 0)
    built = Built(system=s, vehicle=vehicle, events=events)
    if case.axis == "position":
        for sig in ("x", "y"):
            s.add(Schedule(f"ref_{sig}", changes=changes.get(sig, []), unit="m"))
        from bench.control.loader import controller_block

        outer = controller_block("controller", str(resolve(case.controller, case_file)))
        s.add(outer, rate_hz=_rate(outer))
        for p in outer.inputs:
            if p.name in ("ref_x", "ref_y"):
                s.connect(f"{p.name}.y", f"controller.{p.name}")
            else:
                s.connect(loop.measured("position", p.name, ""), f"controller.{p.name}")
        for axis, out in (("roll", "roll_ref"), ("pitch", "pitch_ref")):
            loop.build(axis, case.inner[axis], f"controller.{out}", suffix=f"_{axis}",
                       delay_s=delay_override)
        if "altitude" in case.inner:
            s.add(Schedule("ref_altitude", changes=[], initial=0.0, unit="m"))
            loop.build("altitude", case.inner["altitude"], "ref_altitude.y", suffix="_altitude",
                       delay_s=delay_override)
        for sig in ("x", "y"):
            cmd = "controller.pitch_ref" if sig == "x" else "controller.roll_ref"
            built.measured[sig] = (f"plant.{sig}", cmd, 0.0)
    else:
        ax = AXES[case.axis]
        unit = "m" if case.axis == "altitude" else "rad"
        stim = case.stimulus
        if stim.kind == "chirp":
            s.add(make_block("chirp", "ref", {"mean": 0.0, "amplitude": stim.amplitude_si,
                                              "f0_hz": stim.f0_hz, "f1_hz": stim.f1_hz,
                                              "duration_s": stim.duration_s, "start_s": stim.time_s}))
        else:
            s.add(Schedule("ref", changes=changes["ref"], unit=unit))
        cmd = loop.build(case.axis, case.controller, "ref.y", delay_s=delay_override)
        u_ref = vehicle.hover_command if case.axis == "altitude" else 0.0
        built.measured["ref"] = (f"plant.{ax['y']}", cmd, u_ref)
    _add_faults(case, s)
    _hold_collective(s, vehicle)
    return built


def _hold_collective(s: System, vehicle: VehicleParams) -> None:
    """Drive an undriven ``plant.f_t_cmd`` with the hover command mg/(4 b_T) (eq. 13).

    The plant's own default is computed from *its* parameters (an FMU's from its XML start
    values), so the case states it explicitly from the vehicle it flies.
    """
    plant = s.blocks["plant"]
    if "f_t_cmd" not in {p.name for p in plant.inputs}:
        return
    if any(c.dst == "plant.f_t_cmd" for c in s.connections):
        return
    s.add(make_block("constant", "hover", {"value": vehicle.hover_command, "unit": "1"}))
    s.connect("hover.y", "plant.f_t_cmd")


def _add_faults(case: Case, s: System) -> None:
    """Motor efficiency schedules and disturbance pulses on the plant's optional inputs."""
    by_motor: dict[int, list] = {}
    for f in case.faults:
        by_motor.setdefault(f.motor, []).append((f.time_s, f.efficiency))
    for motor, changes in by_motor.items():
        name = f"fault_motor{motor}"
        s.add(Schedule(name, changes=sorted(changes), initial=1.0, unit="1"))
        s.connect(f"{name}.y", f"plant.eff_{motor}")
    channels = [("force_n", i, port, "N") for i, port in enumerate(("f_wx", "f_wy", "f_wz"))]
    channels += [("torque_nm", i, port, "N.m") for i, port in enumerate(("tau_wx", "tau_wy", "tau_wz"))]
    for key, i, port, unit in channels:
        events = []
        for d in case.disturbances:
            value = getattr(d, key)[i]
            if value:
                events.append((d.time_s, value))
                events.append((d.time_s + d.duration_s, 0.0))
        if events:
            events.sort()
            name = f"disturbance_{port}"
            s.add(Schedule(name, changes=events, unit=unit))
            s.connect(f"{name}.y", f"plant.{port}")
