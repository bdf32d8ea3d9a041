"""The concealed benchmark set: 41 records, frozen (specs and seeds) before any tuning on them.

FROZEN 2026-12-14 03:32 UTC (burst limits set from a check that the effect is active only in the
burst, before any diagnosis ran on them).  Do not edit the specs to improve a score: add a new set
instead.
Tests use other seeds (tests/diagnose), never these.

Categories (issue 9):

* ``closed_loop``: one effect inside the PID loop, which compensates it (light noise);
* ``heavy_noise``: one effect under the paper's Table 3 R noise;
* ``burst``: an effect that only bites in a short aggressive burst of a 60 s record;
* ``two_effects``: two effects at once (including the notes' 60 ms delay + 15 rad/s lag);
* ``mimic``: lag vs delay -- with rich excitation the right one must be named; with a slow
  reference, a filtered feedback and the paper's noise on the log, the answer must be
  ``indistinguishable`` with the truth among the tied candidates;
* ``clean``: no hidden effect, the paper's noise; any effect reported is a false alarm.

``expect`` is ``"set"`` (verdict mismatch, exactly the hidden effects), ``"tie"`` (verdict
indistinguishable, the hidden effect among effects + alternatives) or ``"clean"``.
"""

from __future__ import annotations

from dataclasses import dataclass

from benchmarks.truthsim.axis import TruthSpec


@dataclass(frozen=True)
class Concealed:
    spec: TruthSpec
    expect: str


def _c(name, cat, seed, effects, expect="set", **kw) -> Concealed:
    return Concealed(TruthSpec(name, cat, seed, dict(effects), **kw), expect)


SET: tuple[Concealed, ...] = (
    # -- closed loop compensates the effect (light noise, rich steps)
    _c("cl_bias", "closed_loop", 9101, {"input_bias": 0.015}),
    _c("cl_gain", "closed_loop", 9102, {"gain_error": 0.75}),
    _c("cl_delay", "closed_loop", 9103, {"input_delay": 0.045}),
    _c("cl_lag", "closed_loop", 9104, {"actuator_lag": 12.0}),
    _c("cl_damping", "closed_loop", 9105, {"viscous_damping": 2.5}),
    _c("cl_deadzone", "closed_loop", 9106, {"deadzone": 0.008}),
    _c("cl_quant", "closed_loop", 9107, {"quantization": 0.015}),
    # -- the paper's R
    _c("hn_delay", "heavy_noise", 9201, {"input_delay": 0.06}, noise="paper"),
    _c("hn_gain", "heavy_noise", 9202, {"gain_error": 1.25}, noise="paper"),
    _c("hn_lag", "heavy_noise", 9203, {"actuator_lag": 20.0}, noise="paper"),
    _c("hn_bias", "heavy_noise", 9204, {"input_bias": -0.012}, noise="paper"),
    _c("hn_backlash", "heavy_noise", 9205, {"backlash": 0.03}, noise="paper"),
    _c("hn_sat", "heavy_noise", 9206, {"saturation": 0.08}, noise="paper"),
    # -- only in a short burst of a long record
    _c("bu_sat1", "burst", 9301, {"saturation": 0.05}, reference="burst", duration_s=60.0,
       burst=(20.0, 24.0)),
    _c("bu_sat2", "burst", 9302, {"saturation": 0.06}, reference="burst", duration_s=60.0,
       burst=(41.0, 44.0)),
    _c("bu_sat3", "burst", 9303, {"saturation": 0.07}, reference="burst", duration_s=60.0,
       burst=(8.0, 12.0)),
    _c("bu_rate1", "burst", 9304, {"rate_limit": 5.0}, reference="burst", duration_s=60.0,
       burst=(30.0, 34.0)),
    _c("bu_rate2", "burst", 9305, {"rate_limit": 8.0}, reference="burst", duration_s=60.0,
       burst=(50.0, 54.0)),
    # -- two at once
    _c("two_delay_lag", "two_effects", 9401, {"input_delay": 0.06, "actuator_lag": 15.0}),
    _c("two_delay_sat", "two_effects", 9402, {"input_delay": 0.05, "saturation": 0.06}),
    _c("two_bias_gain", "two_effects", 9403, {"input_bias": 0.01, "gain_error": 0.8}),
    _c("two_lag_dz", "two_effects", 9404, {"actuator_lag": 20.0, "deadzone": 0.01}),
    _c("two_delay_damp", "two_effects", 9405, {"input_delay": 0.03, "viscous_damping": 3.0}),
    _c("two_gain_bl", "two_effects", 9406, {"gain_error": 1.2, "backlash": 0.02}),
    # -- lag vs delay
    _c("mi_lag_rich", "mimic", 9501, {"actuator_lag": 15.0}),
    _c("mi_delay_rich", "mimic", 9502, {"input_delay": 0.06}),
    _c("mi_lag8_rich", "mimic", 9503, {"actuator_lag": 8.0}),
    _c("mi_delay_low", "mimic", 9504, {"input_delay": 0.06}, "tie", noise="paper", reference="slow",
       feedback_noise="low"),
    _c("mi_lag_low", "mimic", 9505, {"actuator_lag": 15.0}, "tie", noise="paper", reference="slow",
       feedback_noise="low"),
    _c("mi_delay40_low", "mimic", 9506, {"input_delay": 0.04}, "tie", noise="paper",
       reference="slow", feedback_noise="low"),
    # -- clean closed loop, the paper's noise
    *(_c(f"clean_{i:02d}", "clean", 9600 + i, {}, "clean", noise="paper") for i in range(8)),
    _c("clean_burst", "clean", 9610, {}, "clean", noise="paper", reference="burst", duration_s=60.0,
       burst=(25.0, 29.0)),
    _c("clean_slow1", "clean", 9611, {}, "clean", noise="paper", reference="slow"),
    _c("clean_slow2", "clean", 9612, {}, "clean", noise="paper", reference="slow",
       feedback_noise="low"),
)
