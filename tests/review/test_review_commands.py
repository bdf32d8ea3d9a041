"""Each review subcommand opens what it wrote: PNG size and axes, CSV columns, HTML spec rows."""

from __future__ import annotations

import csv
import filecmp
import json
import re
import struct
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from bench.cli import main
from bench.recording.reader import Log


def _cli(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return struct.unpack(">II", data[16:24])


def _not_blank(path: Path) -> float:
    import matplotlib.image

    img = matplotlib.image.imread(path)
    return float(np.std(img[..., :3]))


def test_info_json_lists_topics_rates_and_verdicts(loop_log, capsys):
    code, out, err = _cli(["log", "info", loop_log, "--json"], capsys)
    assert code == 0 and err == ""
    info = json.loads(out)
    assert info["complete"] is True and info["duration_s"] == pytest.approx(3.0)
    topics = {t["topic"]: t for t in info["topics"]}
    assert topics["/plant/attitude"]["rate_hz"] == pytest.approx(1000.0)
    assert topics["/controller/roll"]["rate_hz"] == pytest.approx(100.0)
    assert topics["/plant/rates"]["units"] == {"p": "rad/s", "q": "rad/s"}
    assert info["metrics"]["verdict"] == "fail" and len(info["metrics"]["specs"]) == 3
    assert info["metadata"]["bench"]["case"] == "loop"
    code, out, err = _cli(["log", "info", loop_log], capsys)
    assert code == 0 and out == ""  # human table on stderr
    assert "/plant/attitude" in err and "1000 Hz" in err and "fail  roll overshoot" in err
    assert "limit <= 5" in err


def test_plot_default_has_step_and_effort_panels(loop_log, tmp_path, capsys):
    from bench.review.plots import review_figure

    out = tmp_path / "plot.png"
    code, _, err = _cli(["log", "plot", loop_log, "-o", out], capsys)
    assert code == 0, err
    w, h = png_size(out)
    assert w >= 800 and h >= 500 and _not_blank(out) > 0.02
    fig = review_figure(Log(loop_log))
    step_ax, effort_ax = fig.axes
    labels = [t.get_text() for t in step_ax.texts]
    assert any(x.startswith("settled ") for x in labels)
    assert any(x.startswith("overshoot ") for x in labels)
    assert len(step_ax.lines) >= 3 and step_ax.collections  # response, reference, marks; band
    legend = [t.get_text() for t in effort_ax.get_legend().get_texts()]
    assert "/controller/roll:tau_x" in legend and "saturation |u| >= 0.5" in legend
    assert any(x.startswith("effort spec") for x in legend)
    assert any(t.get_text() == "saturation_on" for t in effort_ax.texts)  # event markers


def test_plot_named_signals(loop_log, tmp_path, capsys):
    out = tmp_path / "sig.png"
    code, _, err = _cli(["log", "plot", loop_log, "--signal", "/plant/rates:p", "--signal", "plant.phi",
                         "-o", out], capsys)
    assert code == 0, err
    w, h = png_size(out)
    assert h > w * 0.5 and _not_blank(out) > 0.02
    code, _, err = _cli(["log", "plot", loop_log, "--signal", "/plant/rates:w", "-o", out], capsys)
    assert code == 2 and "no field 'w'" in err and len(err.strip().splitlines()) == 1


def test_export_import_export_is_byte_identical(loop_log, tmp_path, capsys):
    d1, d2, back = tmp_path / "e1", tmp_path / "e2", tmp_path / "back.mcap"
    assert _cli(["log", "export", loop_log, "--csv", d1], capsys)[0] == 0
    with (d1 / "plant.attitude.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time", "tick", "t_ns", "phi", "theta"] and len(rows) == 3002
    assert rows[1][:3] == ["0.000000000", "0", "0"] and rows[-1][0] == "3.000000000"
    with (d1 / "bench.events.csv").open() as fh:
        ev = list(csv.DictReader(fh))
    assert [e["kind"] for e in ev] == ["step", "saturation_on", "saturation_off"]
    assert (d1 / "attachments" / "loop.yaml").read_bytes() == Log(loop_log).attachments["loop.yaml"]
    assert _cli(["log", "import", d1, "-o", back], capsys)[0] == 0
    assert _cli(["log", "export", back, "--csv", d2], capsys)[0] == 0
    cmp = filecmp.dircmp(d1, d2)
    files = sorted(p.name for p in d1.iterdir() if p.is_file())
    assert "log.json" in files and len(files) == 7
    match, mismatch, errors = filecmp.cmpfiles(d1, d2, files + ["attachments/loop.yaml"], shallow=False)
    assert mismatch == [] and errors == [] and not cmp.left_only and not cmp.right_only
    # the imported log carries the same signals, metadata and verdict
    a, b = Log(loop_log), Log(back)
    assert np.array_equal(a.series("/plant/rates:p")[1], b.series("/plant/rates:p")[1])
    assert a.metrics() == b.metrics() and a.metadata == b.metadata


def test_import_rejects_a_damaged_folder(loop_log, tmp_path, capsys):
    d = tmp_path / "e"
    _cli(["log", "export", loop_log, "--csv", d], capsys)
    f = d / "plant.rates.csv"
    lines = f.read_text().splitlines()
    cells = lines[5].split(",")
    cells[3] = "abc"  # the p column of the 5th message
    lines[5] = ",".join(cells)
    f.write_text("\n".join(lines) + "\n")
    code, _, err = _cli(["log", "import", d, "-o", tmp_path / "x.mcap"], capsys)
    assert code == 2 and "plant.rates.csv:6" in err and "expected a number, got 'abc'" in err
    code, _, err = _cli(["log", "import", tmp_path, "-o", tmp_path / "x.mcap"], capsys)
    assert code == 2 and "no log.json" in err


def test_compare_reports_nrmse_and_writes_overlay(tmp_path, capsys):
    from recording_blocks import record_loop

    a, b, c = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "c.mcap"
    record_loop(a, seed=1, noise=0.01)
    record_loop(b, seed=1, noise=0.01)
    record_loop(c, seed=2, noise=0.01)
    out = tmp_path / "cmp.png"
    code, stdout, err = _cli(["log", "compare", a, b, "-o", out, "--json"], capsys)
    assert code == 0, err
    rows = {r["signal"]: r for r in json.loads(stdout)["signals"]}
    assert set(rows) >= {"/plant/attitude:phi", "/plant/rates:p", "/controller/roll:tau_x"}
    assert all(r["max_abs_diff"] == 0 for r in rows.values())
    code, stdout, err = _cli(["log", "compare", a, c, "-o", out, "--json",
                              "--signal", "/plant/attitude:theta",
                              "--signal", "/plant/attitude:phi"], capsys)
    rows = {r["signal"]: r for r in json.loads(stdout)["signals"]}
    # theta is pure sensor noise of another seed: residual about sqrt(2) sigma over a 6-sigma range
    assert 0.1 < rows["/plant/attitude:theta"]["nrmse"] < 0.5
    assert rows["/plant/attitude:phi"]["nrmse"] < rows["/plant/attitude:theta"]["nrmse"]
    w, h = png_size(out)
    assert w >= 800 and _not_blank(out) > 0.02
    code, _, err = _cli(["log", "compare", a, c, "-o", out], capsys)
    assert code == 0 and "NRMSE" in err and "/plant/attitude:theta" in err


class _Rows(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tables, self.imgs, self._cell, self.links = [], [], None, []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = ""
        elif tag == "img":
            self.imgs.append(a.get("src", ""))
        if tag in ("link", "script") or (tag == "img" and not a.get("src", "").startswith("data:")):
            self.links.append(tag)

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.tables[-1][-1].append(self._cell.strip())
            self._cell = None


def test_report_is_self_contained_with_the_spec_table(loop_log, tmp_path, capsys):
    out = tmp_path / "report.html"
    code, _, err = _cli(["report", loop_log, "-o", out], capsys)
    assert code == 0, err
    html = out.read_text()
    p = _Rows()
    p.feed(html)
    spec_table = next(t for t in p.tables if t[0][:5] == ["spec", "metric", "value", "limit", "verdict"])
    body = spec_table[1:]
    assert [r[0] for r in body] == ["roll settling", "roll overshoot", "roll effort"]
    assert [r[3] for r in body] == ["0.7~1", "<= 5", "<= 0.3"]
    assert [r[4] for r in body] == ["pass", "fail", "pass"]
    system = next(t for t in p.tables if t[0][:3] == ["block", "kind", "rate [Hz]"])
    assert [(r[0], r[2]) for r in system[1:]] == [("ref", "1000"), ("controller", "100"), ("plant", "1000")]
    assert len(p.imgs) == 1 and p.imgs[0].startswith("data:image/png;base64,")
    assert p.links == []  # nothing to fetch: no scripts, stylesheets or remote images
    assert re.search(r"real-time factor</td><td class=\"num\">\d", html)
    assert "loop.yaml" in html and "FAIL" in html


def test_report_of_a_log_without_results(tmp_path, capsys):
    from recording_blocks import roll_loop

    from bench.cosim.master import Master
    from bench.recording.recorder import Recorder

    with Recorder(tmp_path / "plain.mcap") as rec:
        Master(roll_loop()).run(0.5, observers=[rec])
    code, _, err = _cli(["report", tmp_path / "plain.mcap", "-o", tmp_path / "r.html"], capsys)
    assert code == 0, err
    html = (tmp_path / "r.html").read_text()
    assert "No spec verdicts in this log" in html and "data:image/png;base64," in html


def test_plot_of_a_log_without_step_events_shows_each_signal_topic(tmp_path):
    from recording_blocks import roll_loop

    from bench.cosim.master import Master
    from bench.recording.recorder import Recorder
    from bench.review.plots import review_figure

    with Recorder(tmp_path / "plain.mcap") as rec:
        Master(roll_loop()).run(0.5, observers=[rec])
    fig = review_figure(Log(tmp_path / "plain.mcap"))
    # one unit per axis, named on it
    assert [ax.get_ylabel() for ax in fig.axes] == ["/controller/roll [1]", "/plant/attitude [rad]",
                                                    "/plant/rates [rad/s]", "/ref/roll [rad]"]
    assert [len(ax.lines) for ax in fig.axes] == [1, 2, 2, 1]
    assert all(len(ax.lines[0].get_xdata()) > 40 for ax in fig.axes)


def test_effort_limits_apply_around_the_controller_offset(tmp_path):
    """Altitude: the command is hover + v with |v| <= limit, and the effort spec is |u - hover|."""
    from recording_blocks import PD, roll_loop

    from bench.cosim.master import Master
    from bench.recording.recorder import Recorder
    from bench.review.plots import review_figure

    class HoverPD(PD):
        offset = 0.48

    s = roll_loop()
    s.blocks["controller"] = HoverPD("controller")
    with Recorder(tmp_path / "alt.mcap") as rec:
        Master(s).run(1.0, observers=[rec])
        rec.event(0.5, "step", signal="plant.phi", r0=0.0, r1=0.1)
        rec.metrics({"specs": [{"name": "effort", "metric": "control_effort", "value": 0.1, "min": None,
                                "max": 0.3, "verdict": "pass"}]})
    log = Log(tmp_path / "alt.mcap")
    assert log.channels["/controller/roll"].metadata["offset"] == "0.48"
    effort_ax = review_figure(log).axes[1]
    legend = [t.get_text() for t in effort_ax.get_legend().get_texts()]
    assert "saturation |u - 0.48| >= 0.5" in legend
    spec_levels = sorted(round(line.get_ydata()[0], 6) for line in effort_ax.lines
                         if line.get_linestyle() == "--")
    assert spec_levels == [0.18, 0.78]
