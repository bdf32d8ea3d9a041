"""Review the way flight engineers do: compare (differences first), tracking, spectra, Foxglove
layouts and transforms, and reviews of a log cut short by a killed run."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from mcap.reader import make_reader

from bench.cli import main
from bench.recording.reader import Log

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).parent
sys.path.insert(0, str(ROOT / "tests" / "recording"))


def _cli(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def _case_log(case: str, path: Path) -> Path:
    from bench.cases.runner import run_case
    from bench.cases.schema import load_case

    f = ROOT / "testcases" / f"{case}.yaml"
    run_case(f, case=load_case(f).model_copy(update={"record": path.name}), write_json=False,
             log_dir=path.parent)
    return path


@pytest.fixture(scope="module")
def roll_log(tmp_path_factory):
    return _case_log("roll_lqg", tmp_path_factory.mktemp("roll") / "roll_lqg.mcap")


@pytest.fixture(scope="module")
def position_log(tmp_path_factory):
    return _case_log("position_lqg_step", tmp_path_factory.mktemp("pos") / "position.mcap")


@pytest.fixture(scope="module")
def flight_log(tmp_path_factory):
    from log_writers import write_ulog_spec

    from bench.recording.imports import import_log

    d = tmp_path_factory.mktemp("flight")
    import_log(write_ulog_spec(d / "f.ulg"), d / "flight.mcap")
    return d / "flight.mcap"


def test_compare_puts_differences_first_and_says_what_it_left_out(tmp_path, capsys):
    from recording_blocks import record_loop

    a, c = tmp_path / "a.mcap", tmp_path / "c.mcap"
    record_loop(a, seed=1, noise=0.01)
    record_loop(c, seed=2, noise=0.01)
    # --json needs no figure
    code, out, err = _cli(["log", "compare", a, c, "--json"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    e = [r["nrmse"] for r in doc["signals"] if r["nrmse"] is not None]
    assert e == sorted(e, reverse=True) and doc["output"] is None
    # the sensor-noise signal (theta: pure noise of another seed) differs most
    assert doc["signals"][0]["signal"] in ("/plant/attitude:theta", "/plant/rates:q")
    assert {"/plant/attitude:phi", "/controller/roll:tau_x"} <= {r["signal"] for r in doc["signals"]}
    code, out, err = _cli(["log", "compare", a, c, "-o", tmp_path / "cmp.png", "--max-panels", "2",
                           "--json"], capsys)
    doc = json.loads(out)
    assert len(doc["shown"]) == 2 and doc["shown"] == [r["signal"] for r in doc["signals"][:2]]
    assert set(doc["left_out"]) == {r["signal"] for r in doc["signals"][2:]}
    code, out, err = _cli(["log", "compare", a, c, "--signals", "/plant/attitude:phi,/plant/rates:p",
                           "--json"], capsys)
    assert {r["signal"] for r in json.loads(out)["signals"]} == {"/plant/attitude:phi", "/plant/rates:p"}
    code, out, err = _cli(["log", "compare", a, c], capsys)
    assert code == 2 and "give -o FIGURE, --json, or both" in err


def test_compare_reads_nested_fields_of_imported_logs(flight_log, tmp_path, capsys):
    code, out, err = _cli(["log", "compare", flight_log, flight_log, "--json"], capsys)
    rows = {r["signal"]: r for r in json.loads(out)["signals"]}
    assert rows["/px4/vehicle_attitude:q[0]"]["max_abs_diff"] == 0
    assert "/px4/esc_status:esc[1].esc_rpm" in rows and "/vehicle:phi" in rows


def test_tracking_pairs_setpoints_with_responses(roll_log, tmp_path):
    from log_writers import write_dataflash

    from bench.recording.imports import import_log
    from bench.review.views import plot_tracking, tracking_pairs

    assert tracking_pairs(Log(roll_log)) == [("/ref:y", "/plant/attitude:phi")]
    ardu = tmp_path / "ardu.mcap"
    import_log(write_dataflash(tmp_path / "f.bin"), ardu)
    pairs = tracking_pairs(Log(ardu))
    assert pairs[:2] == [("/vehicle:ref_phi", "/vehicle:phi"), ("/vehicle:ref_theta", "/vehicle:theta")]
    assert ("/vehicle:ref_p", "/vehicle:p") in pairs
    out = plot_tracking(Log(ardu), tmp_path / "t.png")
    assert out.stat().st_size > 10_000
    assert plot_tracking(Log(roll_log), tmp_path / "r.png").stat().st_size > 10_000


def test_spectra_amplitude_of_a_known_sinusoid(tmp_path):
    from bench.review.views import amplitude_spectrum

    fs, f0, amp = 250.0, 12.0, 0.3
    t = np.arange(0, 20, 1 / fs)
    noise = 0.01 * np.random.default_rng(1).standard_normal(t.size)
    f, a = amplitude_spectrum(amp * np.sin(2 * np.pi * f0 * t) + noise, fs)
    k = int(np.argmax(a))
    assert abs(f[k] - f0) <= 0.5 and a[k] == pytest.approx(amp, rel=0.1)


def test_spectra_view_names_the_missing_signals(flight_log, roll_log, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from bench.review import views

    groups = views._groups(Log(flight_log))
    (rt, rates, rmiss), (ct, cmds, cmiss) = groups
    assert rates == ["/vehicle:p", "/vehicle:q", "/vehicle:r"] and rmiss == []
    assert "/vehicle:tau_x_cmd" in cmds and "/vehicle:m4_cmd" in cmds
    # a case log: the plant's rates, the controller's command
    (_, rates, rmiss), (_, cmds, _) = views._groups(Log(roll_log))
    assert rates == ["/plant/rates:p", "/plant/rates:q", "/plant/rates:r"] and cmds == ["/controller:cmd"]
    out = views.plot_spectra(Log(roll_log), tmp_path / "s.png")
    assert out.stat().st_size > 20_000


@pytest.mark.parametrize("which, kind", [("roll_log", "attitude"), ("position_log", "position"),
                                         ("flight_log", "flight")])
def test_layout_paths_exist_in_the_log(which, kind, request, tmp_path, capsys):
    from bench.review.layout import layout_paths

    path = request.getfixturevalue(which)
    out = tmp_path / "layout.json"
    code, _, err = _cli(["log", "layout", path, "-o", out], capsys)
    assert code == 0 and f"{kind} layout" in err
    doc = json.loads(out.read_text())
    log = Log(path)
    assert doc["bench"]["kind"] == kind and "3D!vehicle" in doc["configById"]
    for p in layout_paths(doc):
        topic = next(t for t in sorted(log.channels, key=len, reverse=True)
                     if p == t or p.startswith(t + "."))
        field = p[len(topic) + 1:]
        assert not field or field in log.signals_of(topic), p
    assert doc["configById"]["3D!vehicle"]["followTf"] == "base_link"


def test_case_logs_carry_the_pose_as_frame_transforms(roll_log):
    with roll_log.open("rb") as fh:
        msgs = [(s, m) for s, _, m in make_reader(fh).iter_messages(topics=["/tf"])]
    assert msgs[0][0].name == "foxglove.FrameTransform"
    first = FrameTransform()
    first.ParseFromString(msgs[0][1].data)
    assert (first.parent_frame_id, first.child_frame_id) == ("world", "ned")
    _, phi = Log(roll_log).series("/plant/attitude:phi")
    for _, m in msgs[1::40]:
        ft = FrameTransform()
        ft.ParseFromString(m.data)
        k = round((ft.timestamp.seconds * 1e9 + ft.timestamp.nanos) / 1e6)  # 1 kHz plant
        q = ft.rotation
        roll = np.arctan2(2 * (q.w * q.x + q.y * q.z), 1 - 2 * (q.x ** 2 + q.y ** 2))
        assert roll == pytest.approx(phi[k], abs=1e-9) and ft.child_frame_id == "base_link"
    assert 290 <= len(msgs) <= 302  # 6 s at 50 Hz


KILLED = textwrap.dedent("""
    import os, signal, sys
    from bench.cases.runner import run_case
    from bench.cases.schema import load_case
    from bench.cosim.master import Observer

    class Kill(Observer):  # the run dies at t = 2.5 s, after its step at 1 s
        def start(self, master): pass
        def tick(self, k, t, Y):
            if t >= 2.5:
                os.kill(os.getpid(), signal.SIGKILL)
        def finish(self, result): pass

    f = {case!r}
    case = load_case(f).model_copy(update={{"record": {name!r}}})
    run_case(f, case=case, write_json=False, observers=[Kill()], log_dir={folder!r})
""")


def test_a_killed_run_still_reviews_and_says_it_is_truncated(tmp_path, capsys):
    log_path = tmp_path / "killed.mcap"
    script = KILLED.format(case=str(ROOT / "testcases" / "roll_lqg.yaml"), name=log_path.name,
                           folder=str(tmp_path))
    child = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert child.returncode == -signal.SIGKILL
    log = Log(log_path)
    kinds = [e["kind"] for e in log.events()]
    # written when they happened, not at the end of the run: the review has its step
    assert kinds[:2] == ["case_start", "step"] and not log.complete
    code, _, err = _cli(["log", "plot", log_path, "-o", tmp_path / "p.png"], capsys)
    assert code == 0
    from bench.review.plots import review_figure

    fig = review_figure(log)
    texts = [t.get_text() for t in fig.texts]
    assert any(t.startswith("TRUNCATED log: reviewed up to t = ") for t in texts)
    assert any("settling band" in (ax.get_legend_handles_labels()[1] or [""])[2] for ax in fig.axes[:1])
    code, _, err = _cli(["report", log_path, "-o", tmp_path / "r.html"], capsys)
    html = (tmp_path / "r.html").read_text()
    assert code == 0 and "Truncated log" in html and "this review covers only them" in html


def test_report_of_an_empty_log_is_one_line(roll_log, tmp_path, capsys):
    for size in (100, 400):
        cut = tmp_path / f"cut{size}.mcap"
        cut.write_bytes(roll_log.read_bytes()[:size])
        code, out, err = _cli(["report", cut, "-o", tmp_path / "r.html"], capsys)
        assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "Traceback" not in err
        assert str(cut) in err
        assert not (tmp_path / "r.html").exists()
