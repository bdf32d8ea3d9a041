"""The headline case recorded end to end: Foxglove layout paths, determinism, review of a real log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bench.recording.reader import Log

ROOT = Path(__file__).resolve().parents[2]
CASE = ROOT / "testcases" / "roll_lqg.yaml"
LAYOUT = ROOT / "docs" / "foxglove_layout.json"


def record_case(path: Path) -> Path:
    """Run testcases/roll_lqg.yaml through the case runner, recording to ``path``."""
    from bench.cases.runner import run_case
    from bench.cases.schema import load_case

    case = load_case(CASE).model_copy(update={"record": path.name})
    run_case(CASE, case=case, write_json=False, log_dir=path.parent)
    return path


@pytest.fixture(scope="module")
def roll_log(tmp_path_factory) -> Path:
    return record_case(tmp_path_factory.mktemp("roll") / "roll_lqg.mcap")


def layout_paths(layout: dict) -> list[tuple[str, str | None]]:
    """(topic, field) of every message path in a Foxglove layout (field None for whole topics)."""
    out = []
    for panel_id, cfg in layout["configById"].items():
        for p in cfg.get("paths", []):
            topic, _, fld = p["value"].partition(".")
            out.append((topic, fld))
        if cfg.get("topicPath"):
            out.append((cfg["topicPath"], None))
    return out


def test_every_foxglove_layout_path_exists_in_a_roll_lqg_recording(roll_log):
    layout = json.loads(LAYOUT.read_text())
    paths = layout_paths(layout)
    assert len(paths) >= 8
    log = Log(roll_log)
    for topic, fld in paths:
        assert topic in log.channels, f"layout topic {topic} not in the roll_lqg log: {sorted(log.channels)}"
        if fld is not None:
            fields = log.fields_of(topic)
            assert fld in fields, f"layout field {topic}.{fld} not in {fields}"
            t, v = log.series(f"{topic}:{fld}")
            assert t.size > 100  # recorded, not just declared
    # every panel the layout tree names is configured
    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])


def test_roll_lqg_log_has_metadata_attachments_verdict_and_rates(roll_log):
    info = Log(roll_log).info()
    assert info.complete and info.duration_s == pytest.approx(6.0)
    md = info.metadata["bench"]
    assert md["case"] == "roll_lqg" and md["seed"] == "1" and md["git_revision"]
    assert {a["name"] for a in info.attachments} >= {"case/roll_lqg.yaml", "controller/roll_lqg.yaml",
                                                   "fmu/modelDescription.xml"}
    m = info.metrics
    assert m["case"] == "roll_lqg" and m["verdict"] in ("pass", "fail") and m["specs"]
    topics = {t.topic: t for t in info.topics}
    plant = [t for t in topics.values() if t.block == "plant"]
    assert plant and all(t.rate_hz == pytest.approx(1000.0) for t in plant)
    assert topics["/controller"].rate_hz == pytest.approx(100.0)
    assert [e["kind"] for e in info.events].count("step") >= 1


def test_same_seed_same_payloads_on_the_real_case(roll_log, tmp_path):
    again = record_case(tmp_path / "again.mcap")
    a = [(t, s, lt, bytes(p)) for t, s, lt, p in Log(roll_log).iter_raw() if t != "/bench/metrics"]
    b = [(t, s, lt, bytes(p)) for t, s, lt, p in Log(again).iter_raw() if t != "/bench/metrics"]
    assert len(a) > 30000 and a == b
    # the verdict message differs only in wall-clock timing fields
    ma, mb = Log(roll_log).metrics(), Log(again).metrics()
    for m in (ma, mb):
        m.pop("wall_s", None)
        m.pop("record", None)
    assert ma == mb


def test_review_of_the_real_log(roll_log, tmp_path):
    from bench.review.plots import review_figure
    from bench.review.report import write_report

    fig = review_figure(Log(roll_log))
    assert len(fig.axes) >= 2 and all(ax.lines for ax in fig.axes)
    html = write_report(roll_log, tmp_path / "r.html").read_text()
    n_specs = len(Log(roll_log).metrics()["specs"])
    assert html.count('<td class="pass">pass</td>') + html.count('<td class="fail">fail</td>') >= n_specs
