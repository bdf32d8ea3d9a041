"""``bench diagnose --case CASE.yaml``: the case's plant (and its modelled delay) is the model.

Decisions (ours):

* the *model* is what the case simulates between the controller's command and the measurement:
  its command delay (``delay_s``, "paper" = the vehicle file) is part of the nominal model as a
  fixed ``input_delay`` effect, so a record of the case itself shows no missing physics;
* the plant is the case's model card when it names one; an FMU or Python plant is replaced by
  its linear axis model K / (s^2 (s + w_m)) from the case's vehicle file (eq. 28-31; height is
  -z, so the altitude gain changes sign), because the replay needs a linear model; on the
  altitude axis the recorded command is absolute, so the hover command mg / (4 b_T) (eq. 13) is
  a fixed ``input_bias`` of minus that value;
* signals: the input is the controller's ``cmd`` and the output the angle sensor's output
  (``sensor_angle`` -- the noisy measurement the loop saw; ``sensor_height`` on altitude),
  addressed in the MCAP as ``TOPIC:FIELD`` by the recorder's topic rule.  ``--input/--output``
  override them (e.g. ``/plant/attitude:phi`` for the true angle of a simulated run).
"""

from __future__ import annotations

from pathlib import Path

from bench.cases.build import AXES, build_case
from bench.cases.schema import load_case, resolve
from bench.errors import ConfigError
from bench.plants.cards import EffectSpec, ModelCard, load_card
from bench.recording.mcapfile import signal_topics


def _address_topic(block, port: str) -> str:
    for topic, ports in signal_topics(block):
        if port in ports:
            return f"{topic}:{port}"
    raise ConfigError(f"block {block.name!r} has no output {port!r}")


def card_from_case(case_path: str | Path) -> tuple[ModelCard, str, list[str]]:
    """(model card, input signal, output signals) for a single-axis test case."""
    case = load_case(case_path)
    if case.axis not in AXES:
        raise ConfigError(f"{case_path}: axis {case.axis!r}: diagnosis replays one axis "
                          f"(roll, pitch, yaw, altitude); give --model for a position case")
    built = build_case(case, case_path)
    s = built.system
    ax = AXES[case.axis]
    meas = "height" if case.axis == "altitude" else "angle"
    sensor = s.blocks.get(f"sensor_{meas}")
    if sensor is not None:
        out_sig = _address_topic(sensor, sensor.outputs[0].name)
    else:
        out_sig = _address_topic(s.blocks["plant"], ax["y"])
    in_sig = _address_topic(s.blocks["controller"], "cmd")
    vehicle = built.vehicle
    delay = s.blocks["delay"]
    delay_s = float(getattr(delay, "delay_s", 0.0) or 0.0)
    if case.plant.card:
        card = load_card(resolve(case.plant.card, case_path)).model_copy(deep=True)
    else:
        k = vehicle.axis_gain(case.axis)
        if case.axis == "altitude":
            k = -k  # eq. 31 is for z (down); the case measures height
        card = ModelCard(kind="transfer_function", name=f"{case.name}_{case.axis}_linear",
                         description=f"eq. 28-31 linear {case.axis} axis from the case's vehicle",
                         input="cmd", output=ax["y"], num=[k],
                         den=[1.0, vehicle.motor_cutoff_rad_s, 0.0, 0.0])
    have = {e.name for e in card.effects}
    if delay_s > 0 and "input_delay" not in have:
        card.effects.append(EffectSpec(name="input_delay", parameters={"delay_s": delay_s}))
    if case.axis == "altitude" and "input_bias" not in have:
        card.effects.append(EffectSpec(name="input_bias", parameters={"bias": -vehicle.hover_command}))
    return card, in_sig, [out_sig]
