"""Vehicle parameters: one schema for plant, design, identification and test cases.

The paper's vehicle (Hong et al. 2023, Sec. 3.1) is ``fmus/quadrotor/params.yaml``;
``bench identify`` writes files of the same schema.  SI units, names carry their unit.

Reconciliations of the paper (DESIGN.md):

* ``thrust_gain_n`` is b_T = 9.134 N per M_cmd, the dynamic fit of eq. (26), which eq. (28)-(31)
  use; the static fit is 8.8381 (Sec. 3.1.3).
* ``drag_gain_nm`` is b_d = 0.13 N·m per M_cmd as rounded in eq. (27) (static fit 0.12973).
* pitch delay = roll delay by symmetry (the paper measured roll and yaw only, Sec. 3.1.5).
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, field_validator

#: the paper's vehicle file, shipped with the FMU sources
DEFAULT_PARAMS = Path(__file__).resolve().parent.parent / "fmus" / "quadrotor" / "params.yaml"


class Delays(BaseModel):
    """Transport delay per axis [s] from command to response onset (Sec. 3.1.5, Fig. 22-24)."""

    model_config = ConfigDict(extra="forbid")
    roll: float = Field(0.06, ge=0)
    pitch: float = Field(0.06, ge=0)
    yaw: float = Field(0.06, ge=0)
    altitude: float = Field(0.0, ge=0)


class VehicleParams(BaseModel):
    """Physical parameters of the quadrotor (defaults: the paper's vehicle)."""

    model_config = ConfigDict(extra="forbid")
    mass_kg: float = Field(1.789, gt=0, description="m, Sec. 3.1.1")
    arm_length_m: float = Field(0.225, gt=0, description="r, Sec. 3.1.1")
    ixx_kg_m2: float = Field(23.5e-3, gt=0, description="I_xx, Sec. 3.1.2")
    iyy_kg_m2: float = Field(23.5e-3, gt=0, description="I_yy = I_xx by symmetry")
    izz_kg_m2: float = Field(36.2e-3, gt=0, description="I_zz, Sec. 3.1.2")
    thrust_gain_n: float = Field(9.134, gt=0, description="b_T per motor per M_cmd, eq. (26)")
    drag_gain_nm: float = Field(0.13, gt=0, description="b_d per motor per M_cmd, eq. (27)")
    motor_cutoff_rad_s: float = Field(15.36, gt=0, description="omega_m, eq. (26)")
    speed_gain_rad_s: float = Field(756.6, gt=0, description="b_omega, eq. (7)")
    thrust_coeff: float = Field(14.769e-6, gt=0, description="K_T, eq. (5)")
    drag_coeff: float = Field(2.1758e-7, gt=0, description="K_d, eq. (6)")
    gravity_m_s2: float = Field(9.81, gt=0)
    delay_s: Delays = Field(default_factory=Delays)

    @field_validator("*", mode="before")
    @classmethod
    def _finite(cls, v):
        if isinstance(v, float) and v != v:
            raise ValueError("must be a finite number, got NaN")
        return v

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
