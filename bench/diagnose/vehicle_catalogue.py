"""The vehicle-level catalogue as search entries: what each effect changes and where it is
searched.

Usage::

    entries = vehicle_entries(replay)            # the entries this record can inform
    fx = apply(entries[:2], [z1, z2], replay.base)

An :class:`Entry` is one catalogue effect on one part of the vehicle (motor 2's efficiency, the
roll axis's delay, the phi output's lag ...), with its numeric parameters searched in a
coordinate ``z`` (linear, or the time constant 1/cutoff for lags so that "absent" is z = 0)
between bounds.  Bounds are *physical* where the effect cannot go further (a delay or a drag
below 0, a lag faster than the log can show) and *search* bounds elsewhere; an estimate within
``BOUND_MARGIN`` of a search bound is refused as "does not fit" (an honesty rule).

Which entries a record gets: every vehicle-level one (``bench.plants.effects.VEHICLE_CATALOGUE``)
that acts on the rig's moving axes and on the recorded outputs, the per-axis input effects
(the single-axis ones, on each moving axis), the output-side lag on each output; the per-axis delay of every
axis is searched from the vehicle's own value (so a modelled 60 ms is re-fitted).
Not searched on a vehicle (ours): ``pole_error`` (a per-motor ``motor_lag`` names the physics
it stood in for), ``viscous_damping`` (``rotational_drag``'s linear term), ``coulomb_friction``,
and output quantisation, which the record's own values reveal without a fit
(:func:`bench.diagnose.vehicle_replay.lattice`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from bench.diagnose.fit import BOUND_MARGIN
from bench.plants import vehicle_model as vm

#: longest yaw fusion time constant searched [s] (ours): a magnetometer corrects the yaw
#: gyro slowly (the roll/pitch constants, corrected by gravity, are searched to 5 s)
YAW_FUSION_MAX_S = 30.0


@dataclass(frozen=True)
class Entry:
    """One searchable effect.

    Attributes
    ----------
    name : str
        Catalogue name (contract vocabulary).
    selector : tuple or None
        ``("motor", 2)``, ``("axis", "roll")`` or ``("output", "phi")``.
    keys : tuple of str
        Reported numeric parameters.
    lo, hi : tuple of float
        Bounds of ``z`` per parameter.
    physical : tuple of (bool, bool)
        Whether each bound is physical (an estimate may sit there).
    absent : tuple of float
        ``z`` of the nominal model (the vehicle's or the card's value).
    fd : tuple of float
        Finite-difference step in ``z``.
    smooth : bool
        Gauss-Newton applies; otherwise a grid (saturation, deadzone, backlash, rate limit,
        quantisation) is searched.
    generic : bool
        A single-axis input effect (its story is not a vehicle part).
    """

    name: str
    selector: tuple | None
    keys: tuple
    lo: tuple
    hi: tuple
    physical: tuple
    absent: tuple
    fd: tuple
    smooth: bool = True
    generic: bool = False
    grid_n: int = 0
    #: z -> reported value per key ("inv": 1/z cutoff from a time constant; "lin": z)
    transform: str = "lin"
    #: a known quantity of the nominal model re-fitted with every set within its stated
    #: accuracy (a datasheet's sensor lag), never reported as an effect
    nuisance: bool = False
    #: fitted keys that are not the effect's reported parameters (the gyro bias's fusion time
    #: constants: evidence, and kept on the corrected card)
    hidden: tuple = ()
    #: fitted keys that describe the record, not the vehicle (the yaw fusion's settling at the
    #: record's start): evidence, not written to the corrected card
    of_record: tuple = ()

    @property
    def label(self) -> str:
        where = "" if self.selector is None else f"[{self.selector[0]}={self.selector[1]}]"
        return f"{self.name}{where}" + ("~nominal" if self.nuisance else "")

    @property
    def k(self) -> int:
        return len(self.keys)

    def reported(self, z) -> dict:
        """:meth:`values` without the hidden keys."""
        return {k: v for k, v in self.values(z).items() if k not in self.hidden}

    @property
    def stage(self) -> str:
        """``sensor``: acts after the body (no re-simulation); ``dynamics`` otherwise."""
        if self.name in ("imu_rotation", "gyro_bias", "accel_bias", "sensor_lag", "sensor_timing"):
            return "sensor"
        return "dynamics"

    def values(self, z) -> dict:
        """Reported parameters for coordinates ``z``."""
        z = np.atleast_1d(np.asarray(z, float))
        out = {}
        for key, zi in zip(self.keys, z):
            if self.transform == "inv":
                out[key] = float(np.inf if zi <= 0 else 1.0 / zi)
            else:
                out[key] = float(zi)
        if self.selector is not None:
            out = {self.selector[0]: self.selector[1], **out}
        return out

    def z_of(self, params: dict) -> np.ndarray:
        out = []
        for key in self.keys:
            v = float(params[key])
            out.append((0.0 if not np.isfinite(v) else 1.0 / v) if self.transform == "inv" else v)
        return np.array(out)

    def at_bound(self, z) -> bool:
        """True when an estimate of a reported key sits within the margin of a *search* bound
        (a hidden key is not the effect: the fusion's yaw time constant of a gyro bias with no
        yaw part is unidentified, and sits anywhere)."""
        z = np.atleast_1d(np.asarray(z, float))
        for key, zi, lo, hi, (plo, phi) in zip(self.keys, z, self.lo, self.hi, self.physical):
            if key in self.hidden:
                continue
            if not self.smooth and lo > 0 and zi > 0:
                # searched on a geometric grid: near a bound on the search's own (log) scale (a
                # rate limit's range spans three decades; 2 % of it in rad/s is 20 x its start)
                zi, lo, hi = np.log(zi), np.log(lo), np.log(hi)
            m = BOUND_MARGIN * (hi - lo)
            if (not plo and zi <= lo + m) or (not phi and zi >= hi - m):
                return True
        return False

    def clip(self, z) -> np.ndarray:
        return np.clip(np.atleast_1d(np.asarray(z, float)), self.lo, self.hi)

    def grid(self) -> np.ndarray:
        """Grid values of a non-smooth (single-parameter) entry, geometric: a dead band, a play
        or a quantiser is often a small fraction of the command's range, and its cost has a
        narrow basin there (from 1e-3 of the range when the range starts at 0)."""
        lo = self.lo[0] if self.lo[0] > 0 else 1e-3 * self.hi[0]
        return np.geomspace(lo, self.hi[0], self.grid_n)


def apply(entries, zs, base: vm.Effects) -> vm.Effects:
    """``base`` with each entry set to its coordinates."""
    fx = base
    for e, z in zip(entries, zs):
        fx = _apply_one(fx, e, np.atleast_1d(np.asarray(z, float)))
    return fx


def _apply_one(fx: vm.Effects, e: Entry, z: np.ndarray) -> vm.Effects:
    sel = e.selector
    if e.name == "motor_efficiency":
        return fx.with_value("efficiency", sel[1] - 1, float(z[0]))
    if e.name == "motor_lag":
        return fx.with_value("cutoff", sel[1] - 1, float(1.0 / z[0]))
    if e.name == "thrust_drift":
        return replace(fx, thrust_drift=float(z[0]))
    if e.name == "cg_offset":
        return replace(fx, cg=(float(z[0]), float(z[1])))
    if e.name == "rotational_drag":
        i = ("roll", "pitch", "yaw").index(sel[1])
        return fx.with_value("drag_lin", i, float(z[0])).with_value("drag_quad", i, float(z[1]))
    if e.name == "imu_rotation":
        return replace(fx, imu_rotation=tuple(float(v) for v in z))
    if e.name == "gyro_bias":
        return replace(fx, gyro_bias=tuple(float(v) for v in z[:3]),
                       fusion_s=(float(z[3]), float(z[4])) if z.size > 3 else fx.fusion_s,
                       fusion_yaw_unsettled=float(z[5]) if z.size > 5 else fx.fusion_yaw_unsettled)
    if e.name == "accel_bias":
        return replace(fx, accel_bias=tuple(float(v) for v in z[:3]),
                       accel_fusion=float(z[3]) if z.size > 3 else fx.accel_fusion)
    if e.name == "input_delay":
        return fx.with_value("delay", vm.AXES.index(sel[1]), float(max(z[0], 0.0)))
    if e.name in ("viscous_damping", "coulomb_friction"):
        i = ("roll", "pitch", "yaw").index(sel[1])
        return fx.with_value("damping" if e.name == "viscous_damping" else "friction", i,
                             float(max(z[0], 0.0)))
    if e.name == "sensor_timing":  # a nuisance: the fused outputs' latency in the log
        sens = {k: dict(v) for k, v in fx.sensors.items()}
        for o in sel[1]:
            sens.setdefault(o, {})["delay_s"] = float(max(z[0], 0.0))
        return replace(fx, sensors=sens)
    if e.name == "sensor_lag":
        if z[0] <= 0:
            return fx
        sens = {k: dict(v) for k, v in fx.sensors.items()}
        sens.setdefault(sel[1], {})["extra_lag"] = float(1.0 / z[0])  # after a stated lag
        return replace(fx, sensors=sens)
    # per-axis input effects (single-axis meaning)
    v = float(z[0])
    if e.name == "actuator_lag":
        if v <= 0:
            return fx
        v = 1.0 / v
    if e.name in ("saturation", "rate_limit") and not np.isfinite(v):
        return fx
    return fx.with_value("axis", (sel[1], e.name), v)


def vehicle_entries(r) -> list[Entry]:
    """The entries record ``r`` (a :class:`~bench.diagnose.vehicle_replay.VehicleReplay`) can
    inform."""
    veh = r.vehicle
    rig = r.rig
    outs = set(r.names)
    T = float(r.rec.t[-1] - r.rec.t[0])
    h = r.h
    axes = {"free": ("collective", "roll", "pitch", "yaw"), "roll": ("roll",), "pitch": ("pitch",),
            "yaw": ("yaw",), "altitude": ("collective",)}[rig]
    motors = {"free": (1, 2, 3, 4), "roll": (1, 3), "pitch": (2, 4), "yaw": (1, 2, 3, 4),
              "altitude": (1, 2, 3, 4)}[rig]
    delays = r.base.delays(veh)
    w_m = r.base.cutoffs(veh)
    E: list[Entry] = []
    S = (False, False)  # both bounds are search bounds
    for m in motors:
        E.append(Entry("motor_efficiency", ("motor", m), ("efficiency",), (0.3,), (1.6,), (S,),
                       (r.base.efficiency[m - 1],), (0.02,)))
    for m in motors:
        tau = 1.0 / w_m[m - 1]
        E.append(Entry("motor_lag", ("motor", m), ("cutoff_rad_s",), (tau / 5.0,), (tau * 5.0,),
                       (S,), (tau,), (0.05 * tau,), transform="inv"))
    E.append(Entry("thrust_drift", None, ("rate_per_s",), (-0.6 / T,), (0.6 / T,), (S,),
                   (r.base.thrust_drift,), (0.02 / T,)))
    if rig in ("free", "roll", "pitch"):
        E.append(Entry("cg_offset", None, ("x_m", "y_m"), (-0.05, -0.05), (0.05, 0.05), (S, S),
                       tuple(r.base.cg), (0.002, 0.002)))
    for i, ax in enumerate(("roll", "pitch", "yaw")):
        if ax not in axes:
            continue
        if rig == "free":
            E.append(Entry("rotational_drag", ("axis", ax), ("linear", "quadratic"), (0.0, 0.0),
                           (0.3, 0.2), ((True, False), (True, False)),
                           (r.base.drag_lin[i], r.base.drag_quad[i]), (0.002, 0.0005)))
        else:  # a stand's bearing (per unit inertia, the single-axis catalogue's meaning); its
            # viscous damping is the linear drag, which is therefore not searched twice
            E.append(Entry("viscous_damping", ("axis", ax), ("coefficient",), (0.0,), (20.0,),
                           ((True, False),), (r.base.damping[i],), (0.05,)))
            E.append(Entry("coulomb_friction", ("axis", ax), ("level",), (0.0,), (20.0,),
                           ((True, False),), (r.base.friction[i],), (0.02,)))
    imu_outs = outs & {"phi", "theta", "psi", "p", "q", "r", "acc_x", "acc_y", "acc_z"}
    if imu_outs:
        E.append(Entry("imu_rotation", None, ("roll_rad", "pitch_rad", "yaw_rad"), (-0.2,) * 3,
                       (0.2,) * 3, (S, S, S), tuple(r.base.imu_rotation), (0.002,) * 3))
    if outs & {"p", "q", "r"}:
        # with the attitude fusion's time constants (roll/pitch, yaw): a biased gyro offsets
        # the fused angles by bias x constant; without fused angles in the record they are moot
        # and, with a fused yaw, how far the yaw offset was from settled when the record began
        fused = bool(outs & {"phi", "theta", "psi"})
        yaw = "psi" in outs
        extra = (("fusion_rp_s", "fusion_yaw_s") if fused else ()) + (
            ("fusion_yaw_unsettled",) if yaw else ())
        E.append(Entry("gyro_bias", None, ("p", "q", "r") + extra,
                       (-0.3,) * 3 + ((0.0, 0.0) if fused else ()) + ((0.0,) if yaw else ()),
                       (0.3,) * 3 + ((5.0, YAW_FUSION_MAX_S) if fused else ())
                       + ((1.0,) if yaw else ()),
                       (S, S, S) + (((True, False), (True, False)) if fused else ())
                       + (((True, True),) if yaw else ()),
                       tuple(r.base.gyro_bias) + (tuple(r.base.fusion_s) if fused else ())
                       + ((r.base.fusion_yaw_unsettled,) if yaw else ()),
                       (0.002,) * 3 + ((0.05, 0.05) if fused else ()) + ((0.02,) if yaw else ()),
                       hidden=("fusion_rp_s", "fusion_yaw_s", "fusion_yaw_unsettled"),
                       of_record=("fusion_yaw_unsettled",)))
    if outs & {"acc_x", "acc_y", "acc_z"}:
        # with the share of it the fused roll and pitch take up (their gravity reference tilts)
        fused = bool(outs & {"phi", "theta"})
        E.append(Entry("accel_bias", None, ("x", "y", "z") + (("fusion_share",) if fused else ()),
                       (-3.0,) * 3 + ((0.0,) if fused else ()), (3.0,) * 3 + ((2.0,) if fused else ()),
                       (S, S, S) + (((True, False),) if fused else ()),
                       tuple(r.base.accel_bias) + ((r.base.accel_fusion,) if fused else ()),
                       (0.02,) * 3 + ((0.05,) if fused else ()), hidden=("fusion_share",)))
    for i, ax in enumerate(vm.AXES):
        if ax not in axes:
            continue
        E.append(Entry("input_delay", ("axis", ax), ("delay_s",), (0.0,), (0.3,), ((True, False),),
                       (float(delays[i]),), (0.002,)))
        u = r.rec.U[i]
        us = float(np.percentile(np.abs(u - np.median(u)), 99)) or float(np.max(np.abs(u))) or 1.0
        umax = float(np.max(np.abs(u))) or 1.0
        have = r.base.axis.get(ax, {})
        E.append(Entry("input_bias", ("axis", ax), ("bias",), (-us,), (us,), (S,),
                       (have.get("input_bias", 0.0),), (0.02 * us,), generic=True))
        E.append(Entry("gain_error", ("axis", ax), ("factor",), (0.3,), (3.0,), (S,),
                       (have.get("gain_error", 1.0),), (0.02,), generic=True))
        lag = have.get("actuator_lag")
        E.append(Entry("actuator_lag", ("axis", ax), ("cutoff_rad_s",), (0.0,), (0.5,),
                       ((True, False),), (0.0 if lag is None else 1.0 / lag,), (0.005,),
                       generic=True, transform="inv"))
        if ax != "collective":
            E.append(Entry("saturation", ("axis", ax), ("limit",), (0.05 * umax,), (umax,), ((False, True),),
                           (np.inf,), (0.0,), smooth=False, generic=True, grid_n=10))
            E.append(Entry("deadzone", ("axis", ax), ("width",), (0.0,), (0.5 * us,),
                           ((True, False),), (0.0,), (0.0,), smooth=False, generic=True, grid_n=10))
            E.append(Entry("backlash", ("axis", ax), ("width",), (0.0,), (us,), ((True, False),),
                           (0.0,), (0.0,), smooth=False, generic=True, grid_n=10))
        # from 1 % of the command's typical fast rate (its 99th percentile: a closed-loop
        # command's largest step is a noise spike, 10-50 times that) to its fastest change,
        # above which a limit does nothing
        rates = np.abs(np.diff(u)) / h
        du = float(np.max(rates)) or 1.0
        du_lo = 0.01 * (float(np.percentile(rates, 99)) or du)
        E.append(Entry("rate_limit", ("axis", ax), ("rate_per_s",), (du_lo,), (du,), (S,),
                       (np.inf,), (0.0,), smooth=False, generic=True, grid_n=12))
        E.append(Entry("quantization", ("axis", ax), ("step",), (0.0,), (0.25 * us,),
                       ((True, False),), (0.0,), (0.0,), smooth=False, generic=True, grid_n=10))
    for o in r.names:
        lag = r.base.sensors.get(o, {}).get("extra_lag")  # a card's own sensor_lag effect
        E.append(Entry("sensor_lag", ("output", o), ("cutoff_rad_s",), (0.0,), (0.5,),
                       ((True, False),), (0.0 if lag is None else 1.0 / lag,), (0.003,),
                       transform="inv"))
    return E
