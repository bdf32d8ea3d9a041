"""Vehicle parameters: one schema for plant, design, identification and test cases.

Usage: ``v = load_vehicle("my_vehicle.yaml", {"mass_kg": 1.9})``; ``v.hover_command``,
``v.axis_gain("roll")`` (2687 for the paper's vehicle, eq. 28).

The paper's vehicle (Hong et al. 2023, Sec. 3.1) is ``fmus/quadrotor/params.yaml``;
``bench identify`` writes files of the same schema.  SI units, names carry their unit.

Reconciliations of the paper (docs/design.md):

* ``thrust_gain_n`` is b_T = 9.134 N per M_cmd, the dynamic fit of eq. (26), which eq. (28)-(31)
  use; the static fit is 8.8381 (Sec. 3.1.3).
* ``drag_gain_nm`` is b_d = 0.13 N·m per M_cmd as rounded in eq. (27) (static fit 0.12973).
* pitch delay = roll delay by symmetry (the paper measured roll and yaw only, Sec. 3.1.5).

Every field has a physical range checked at load (ours, wide enough for any multirotor from a
20 g micro quad to a 1 t heavy lifter, narrow enough to refuse a typo or ``1e308``); ``bench schema
vehicle``'s JSON Schema lists them as ``minimum``/``maximum``.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from bench.resources import shipped
from bench.yamlio import bounded

#: the paper's vehicle file, shipped with the FMU sources
DEFAULT_PARAMS = shipped("fmus/quadrotor/params.yaml")


#: a transport delay [s]: 0 .. 10 s (ours; the paper's are 60 ms, Sec. 3.1.5)
Delay = bounded(0.0, 10.0, "s")


class Delays(BaseModel):
    """Transport delay per axis [s] from command to response onset (Sec. 3.1.5, Fig. 22-24)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    roll: Delay = 0.06
    pitch: Delay = 0.06
    yaw: Delay = 0.06
    altitude: Delay = 0.0


class VehicleParams(BaseModel):
    """Physical parameters of the quadrotor (defaults: the paper's vehicle)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    mass_kg: bounded(0.001, 1000.0, "kg") = Field(1.789, description="m, Sec. 3.1.1")
    arm_length_m: bounded(0.001, 10.0, "m") = Field(0.225, description="r, Sec. 3.1.1")
    ixx_kg_m2: bounded(1e-8, 1e4, "kg m2") = Field(23.5e-3, description="I_xx, Sec. 3.1.2")
    iyy_kg_m2: bounded(1e-8, 1e4, "kg m2") = Field(23.5e-3, description="I_yy = I_xx by symmetry")
    izz_kg_m2: bounded(1e-8, 1e4, "kg m2") = Field(36.2e-3, description="I_zz, Sec. 3.1.2")
    thrust_gain_n: bounded(1e-4, 1e5, "N") = Field(9.134, description="b_T per motor per M_cmd, eq. (26)")
    drag_gain_nm: bounded(1e-7, 1e4, "N m") = Field(0.13, description="b_d per motor per M_cmd, eq. (27)")
    motor_cutoff_rad_s: bounded(0.01, 1e5, "rad/s") = Field(15.36, description="omega_m, eq. (26)")
    speed_gain_rad_s: bounded(1.0, 1e6, "rad/s") = Field(756.6, description="b_omega, eq. (7)")
    thrust_coeff: bounded(1e-14, 1.0, "N s2/rad2") = Field(14.769e-6, description="K_T, eq. (5)")
    drag_coeff: bounded(1e-16, 1.0, "N m s2/rad2") = Field(2.1758e-7, description="K_d, eq. (6)")
    gravity_m_s2: bounded(0.1, 100.0, "m/s2") = 9.81
    delay_s: Delays = Field(default_factory=Delays)

    # -- derived quantities (eq. 13, 28-31) --------------------------------------------------
    @property
    def hover_command(self) -> float:
        """f_tCMD at hover, mg / (4 b_T) (eq. 13)."""
        return self.mass_kg * self.gravity_m_s2 / (4 * self.thrust_gain_n)

    def axis_gain(self, axis: str) -> float:
        """Numerator K of K / (s^2 (s + omega_m)) for ``axis`` (eq. 28-31; altitude is for z, NED).

        roll/pitch: 2 r b_T omega_m / I; yaw: 4 b_d omega_m / I_zz; altitude (z): -4 b_T omega_m / m.
        """
        w = self.motor_cutoff_rad_s
        if axis == "roll":
            return 2 * self.arm_length_m * self.thrust_gain_n * w / self.ixx_kg_m2
        if axis == "pitch":
            return 2 * self.arm_length_m * self.thrust_gain_n * w / self.iyy_kg_m2
        if axis == "yaw":
            return 4 * self.drag_gain_nm * w / self.izz_kg_m2
        if axis == "altitude":
            return -4 * self.thrust_gain_n * w / self.mass_kg
        raise ValueError(f"axis: expected roll, pitch, yaw or altitude, got {axis!r}")


def load_vehicle(path: str | Path | None = None, overrides: dict | None = None) -> VehicleParams:
    """Read a vehicle parameter file (default: the paper's vehicle) and apply ``overrides``.

    Raises
    ------
    ConfigError
        Unknown keys (with the nearest valid one), wrong types or non-positive values, with file:line.
    """
    from bench.yamlio import load_yaml, validate

    data = {}
    src = None
    if path is not None or DEFAULT_PARAMS.exists():
        src = Path(path) if path is not None else DEFAULT_PARAMS
        data = load_yaml(src)
    merged = dict(data or {})
    for key, value in (overrides or {}).items():
        if key == "delay_s" and isinstance(value, dict):
            merged["delay_s"] = {**dict(merged.get("delay_s") or {}), **value}
        else:
            merged[key] = value
    return validate(VehicleParams, merged, source=str(src) if src else "<vehicle>",
                    lines_from=data)
