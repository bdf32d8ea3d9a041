"""Controller files: every shipped file loads; bad files give one clear line each."""

import glob
import json
from pathlib import Path

import pytest

from bench.control.config import ControllerFile
from bench.control.loader import controller_block, estimator_block, load_controller
from bench.cosim.system import System
from bench.errors import ConfigError

FILES = sorted(glob.glob("controllers/*.yaml"))
ROLL_LQG = Path("controllers/roll_lqg.yaml").read_text()


def write(tmp_path, text, name="c.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def error_of(path, fn=load_controller, **kw):
    with pytest.raises(ConfigError) as exc:
        fn(path, **kw) if fn is load_controller else fn("ctrl", path, **kw)
    return str(exc.value)


def test_every_controller_kind_is_shipped():
    kinds = {(load_controller(f).axis, load_controller(f).type, Path(f).stem) for f in FILES}
    have = {(a, t) for a, t, _ in kinds}
    for axis in ("roll", "pitch", "yaw"):
        for typ in ("pid", "leadlag", "lqr", "lqg"):
            assert (axis, typ) in have
    assert {("altitude", "leadlag"), ("altitude", "lqg"), ("position", "lqg")} <= have
    assert {"position_lqg", "position_lqg_integrator"} <= {n for _, _, n in kinds}


@pytest.mark.parametrize("file", FILES, ids=lambda f: Path(f).stem)
def test_each_file_builds_its_blocks_and_labels_its_source(file):
    cfg = load_controller(file)
    assert cfg.rate_hz == 100.0 and cfg.source in ("paper", "ours")
    text = Path(file).read_text()
    if cfg.source == "paper":
        assert cfg.reference
    blk = controller_block("ctrl", file, step_s=1e-3)
    assert blk.period_ticks == 10 and blk.feedthrough
    est = estimator_block("kf", file, step_s=1e-3)
    assert (est is not None) == (cfg.type == "lqg" and cfg.axis != "position")
    # values the paper does not give are labelled ours in the file
    if cfg.axis in ("altitude", "position") or cfg.type in ("pid", "leadlag"):
        assert "ours" in text


def test_headline_roll_lqg_is_the_4_weight_motor_design():
    cfg = load_controller("controllers/roll_lqg.yaml")
    assert cfg.design_model == "motor" and cfg.lq.Q == [80, 0, 0, 3000] and cfg.lq.R == 1000
    assert cfg.estimator.Q == 1e-2 and cfg.estimator.R == [2.5e-4, 5e-2]


def test_unknown_key_one_line_with_line_and_suggestion(tmp_path):
    p = write(tmp_path, ROLL_LQG.replace("  predict_delay: true", "  predict_dleay: true"))
    msg = error_of(p)
    line = next(i for i, l in enumerate(ROLL_LQG.splitlines(), 1) if l.startswith("  predict_delay"))
    problems = [l for l in msg.splitlines() if "predict_dleay" in l]
    assert len(problems) == 1
    assert f"{p}:{line}" in problems[0] and "did you mean 'predict_delay'" in problems[0]


@pytest.mark.parametrize("R", ["0", "-1000", "[[1, 2], [2, 1]]"])
def test_non_positive_definite_R(tmp_path, R):
    p = write(tmp_path, ROLL_LQG.replace("  R: 1000", f"  R: {R}"))
    msg = error_of(p)
    line = next(i for i, l in enumerate(ROLL_LQG.splitlines(), 1) if l.startswith("  R: 1000"))
    assert "\n" not in msg
    assert msg.startswith(f"{p}:{line}: lq.R: expected a positive definite input weight")


def test_uncontrollable_design_model(tmp_path):
    text = """name: bad
axis: roll
type: lqr
design_model: custom
model:
  A: [[0, 1], [0, 0]]
  B: [[1], [0]]          # drives the angle only: the rate is not reachable
source: ours
lq: {Q: [1, 1, 1], R: 1}
"""
    msg = error_of(write(tmp_path, text))
    assert "\n" not in msg and "not controllable" in msg and ":9:" in msg


def test_unobservable_estimator_model(tmp_path):
    text = ROLL_LQG.replace("  R: [2.5e-4, 5.0e-2]", "  measure: [accel]\n  R: [1.0e-2]")
    msg = error_of(write(tmp_path, text))
    assert "\n" not in msg and "not observable" in msg
    line = next(i for i, l in enumerate(text.splitlines(), 1) if "measure:" in l)
    assert f":{line}:" in msg


def test_rate_not_a_multiple_of_the_master_step(tmp_path):
    p = write(tmp_path, ROLL_LQG.replace("rate_hz: 100            # ours", "rate_hz: 300"))
    msg = error_of(p, controller_block, step_s=1e-3)
    line = next(i for i, l in enumerate(ROLL_LQG.splitlines(), 1) if l.startswith("rate_hz"))
    assert msg.startswith(f"{p}:{line}: rate_hz: 300 Hz is not a whole number of 0.001 s")
    # the same through a system: the block reports it at validation, with its name
    from control_loops import StepRef  # noqa: F401  (tests/control on sys.path)

    blk = controller_block("ctrl", p)
    s = System(step_s=1e-3).add(blk)
    with pytest.raises(ConfigError) as exc:
        s.validate()
    assert "block 'ctrl': rate_hz 300 Hz is not a whole number" in str(exc.value)


def test_missing_section_and_type_mismatch(tmp_path):
    text = ROLL_LQG.replace("type: lqg", "type: pid")
    msg = error_of(write(tmp_path, text))
    assert "type 'pid' needs a 'pid' section" in msg


def test_wrong_number_of_weights(tmp_path):
    p = write(tmp_path, ROLL_LQG.replace("Q: [80, 0, 0, 3000]", "Q: [80, 0, 3000]"))
    msg = error_of(p)
    assert "expected 4 weights" in msg and "\n" not in msg


def test_overrides_are_validated_like_the_file():
    blk = controller_block("ctrl", "controllers/roll_lqg.yaml", rate_hz=200.0, step_s=1e-3)
    assert blk.period_ticks == 5
    with pytest.raises(ConfigError) as exc:
        controller_block("ctrl", "controllers/roll_lqg.yaml", rate_hz=-1)
    assert "rate_hz" in str(exc.value)


def test_schema_command_writes_the_controller_schema(capsys):
    from bench.cli import main

    assert main(["schema", "controller"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["properties"].keys() >= {"name", "axis", "type", "rate_hz", "lq", "estimator"}
    assert schema["additionalProperties"] is False
    assert ControllerFile.model_json_schema()["title"] == "ControllerFile"


def test_position_attitude_model_must_exist(tmp_path):
    text = Path("controllers/position_lqg.yaml").read_text().replace(
        "attitude_model: roll_lqg.yaml", "attitude_model: nowhere.yaml")
    p = write(tmp_path, text)
    msg = error_of(p)
    line = next(i for i, l in enumerate(text.splitlines(), 1) if "attitude_model:" in l)
    assert "\n" not in msg and msg.startswith(f"{p}:{line}: estimator.attitude_model: file not found")


@pytest.mark.parametrize("method", ["tustin", "zoh", "matched"])
def test_every_discretisation_the_file_accepts_builds_and_matches_python_control(tmp_path, method):
    """``method: matched`` used to pass the file check and then crash the run with a traceback."""
    import control
    import numpy as np

    inner = {"gain": 26, "zeros": [-4, -15, -18], "poles": [-1, -50, -50, -50]}  # no integrator
    text = Path("controllers/roll_leadlag.yaml").read_text().replace("method: tustin", f"method: {method}")
    text = text.replace("poles: [0, -50, -50, -50]", "poles: [-1, -50, -50, -50]")
    blk = controller_block("ctrl", str(write(tmp_path, text)))
    Ci = blk.Ci
    got = control.ss(Ci.A, Ci.B[:, None], Ci.C[None, :], Ci.D, blk.h)
    want = control.c2d(control.tf(26 * np.poly(inner["zeros"]), np.poly(inner["poles"])), blk.h,
                       method=method)
    for z in np.linspace(1.1, 3.0, 5):  # the same discrete transfer function off the unit circle
        assert abs(complex(got(z)) - complex(want(z))) < 1e-9 * max(1.0, abs(complex(want(z))))


def test_matched_discretisation_of_an_integrator_is_one_line(tmp_path, capsys):
    from bench.cli import main

    text = Path("controllers/roll_leadlag.yaml").read_text().replace("method: tustin", "method: matched")
    assert main(["design", str(write(tmp_path, text))]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pole at s = 0" in err and "Traceback" not in err
    assert "c.yaml:11: compensator: method: matched" in err  # the section's line
