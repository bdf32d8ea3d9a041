"""``bench log layout LOG.mcap -o layout.json``: a Foxglove layout made for the log's case kind.

Usage: ``doc = layout_for(Log(path))``; Foxglove: Layouts -> Import from file.

The kind is read from the log: ``attitude`` (a step on ``phi``/``theta``/``psi``), ``altitude``
(``height``), ``position`` (``x``/``y``), ``hil`` (``/hil/timing`` topics), ``flight`` (an
imported log's ``/vehicle``), else ``signals``.  Every layout has the 3D panel following the
vehicle (``/tf``: ``world -> ned -> base_link``) when the log has a pose, the reference against the
response of the stepped axis, the controller's commands (one plot per unit), the events in
Foxglove's Log panel (``/bench/log``) and the run's ``/bench/metrics``; ``hil`` adds the loop's
lateness and execution time per period and the timing summary; ``flight`` plots the vehicle
record's attitude, rates, commands and motors against their setpoints.

Every message path is checked against the log before it is written (a test holds it), so a layout
never shows an empty plot for a field that is not there.
"""

from __future__ import annotations

from bench.errors import DataError
from bench.recording import foxglove as fx
from bench.recording.mcapfile import METRICS_TOPIC, VEHICLE_TOPIC
from bench.review.plots import _unit, effort_addresses, step_views

_PLOT = {"showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True, "legendDisplay": "floating",
         "showPlotValuesInLegend": True, "isSynced": True, "xAxisVal": "timestamp", "sidebarDimension": 240}


def foxglove_path(address: str) -> str:
    """``/plant/attitude:phi`` -> ``/plant/attitude.phi`` (Foxglove's message path syntax)."""
    topic, _, field = address.rpartition(":")
    return f"{topic}.{field}"


def _plot(title: str, addresses: list[tuple[str, str]]) -> dict:
    return {"title": title, **_PLOT,
            "paths": [{"value": foxglove_path(a), "enabled": True, "timestampMethod": "receiveTime",
                       "label": label} for a, label in addresses]}


def case_kind(log) -> str:
    """``attitude``, ``altitude``, ``position``, ``hil``, ``flight`` or ``signals``."""
    if any(t.startswith("/hil/timing") for t in log.channels):
        return "hil"
    if VEHICLE_TOPIC in log.channels:
        return "flight"
    for v in step_views(log):
        f = v["address"].rpartition(":")[2]
        if f in ("phi", "theta", "psi"):
            return "attitude"
        if f in ("height", "z"):
            return "altitude"
        if f in ("x", "y"):
            return "position"
    return "signals"


def _split(ids: list[str]) -> dict | str:
    """A Foxglove mosaic: the panels stacked in a column."""
    if len(ids) == 1:
        return ids[0]
    return {"first": ids[0], "second": _split(ids[1:]), "direction": "column",
            "splitPercentage": 100 / len(ids)}


def layout_for(log) -> dict:
    """The layout document (see the module docstring)."""
    kind = case_kind(log)
    panels: dict[str, dict] = {}
    plots: list[str] = []

    def add_plot(key: str, title: str, addresses: list[tuple[str, str]]) -> None:
        if addresses:
            panels[f"Plot!{key}"] = _plot(title, addresses)
            plots.append(f"Plot!{key}")

    for i, v in enumerate(step_views(log)):
        resp = v["address"]
        refs = [(f"{t}:{f}", f"reference {t}") for t, ch in sorted(log.channels.items())
                if ch.metadata.get("block", "").startswith("ref") for f in log.signals_of(t)
                if _unit(log, f"{t}:{f}") == _unit(log, resp)]
        unit = _unit(log, resp)
        title = f"{resp.rpartition(':')[2]}: reference vs response" + (f" [{unit}]" if unit else "")
        add_plot(f"step{i}", title, refs[:1] + [(resp, resp)])
    eff = effort_addresses(log)
    by_unit: dict[str, list[str]] = {}
    for a in eff:
        by_unit.setdefault(_unit(log, a), []).append(a)
    for j, (unit, addrs) in enumerate(by_unit.items()):
        add_plot(f"effort{j}", "controller commands" + (f" [{unit}]" if unit else ""),
                 [(a, a) for a in addrs])
    if kind == "flight":
        have = set(log.signals_of(VEHICLE_TOPIC))
        v = VEHICLE_TOPIC
        for axis, unit in (("phi", "rad"), ("theta", "rad"), ("psi", "rad"), ("p", "rad/s"),
                           ("q", "rad/s"), ("r", "rad/s"), ("height", "m")):
            add_plot(f"track_{axis}", f"{axis}: setpoint vs response [{unit}]",
                     [(f"{v}:{n}", n) for n in (f"ref_{axis}", axis) if n in have])
        add_plot("torque", "torque and thrust commands [1]",
                 [(f"{v}:{n}", n) for n in ("tau_x_cmd", "tau_y_cmd", "tau_z_cmd", "f_t_cmd") if n in have])
        add_plot("motors", "motor commands [1]", [(f"{v}:m{i}_cmd", f"m{i}_cmd") for i in range(1, 5)
                                                  if f"m{i}_cmd" in have])
    if kind == "hil":
        if "/hil/timing/period" in log.channels:
            add_plot("lateness", "loop period: lateness and execution time [us]",
                     [("/hil/timing/period:lateness_us", "lateness"),
                      ("/hil/timing/period:exec_us", "execution")])
    if not plots:  # nothing recognised: the first numeric signals, one plot per unit
        by: dict[str, list[str]] = {}
        for t in sorted(log.channels):
            if t.startswith("/bench/") or log.channels[t].message_encoding != "json":
                continue
            for f in log.signals_of(t):
                by.setdefault(_unit(log, f"{t}:{f}"), []).append(f"{t}:{f}")
        for j, (unit, addrs) in enumerate(list(by.items())[:4]):
            add_plot(f"signals{j}", "signals" + (f" [{unit}]" if unit else ""), [(a, a) for a in addrs[:6]])
    if not plots:
        raise DataError(f"{log.path}: no numeric signals to lay out")
    side: list[str] = []
    if fx.TF_TOPIC in log.channels:
        panels["3D!vehicle"] = {
            "cameraState": {"distance": 6, "perspective": True, "phi": 60, "thetaOffset": 45,
                            "targetOffset": [0, 0, 0], "target": [0, 0, 0], "fovy": 45, "near": 0.5,
                            "far": 5000, "targetOrientation": [0, 0, 0, 1]},
            "followMode": "follow-pose", "followTf": fx.BODY,
            "scene": {"enableStats": False},
            "transforms": {"showLabel": True, "axisScale": 1, "lineWidth": 2},
            "topics": {fx.TF_TOPIC: {"visible": True}},
            "layers": {"grid": {"visible": True, "frameLocked": True, "label": "Grid", "instanceId": "grid",
                                "layerId": "foxglove.Grid", "size": 20, "divisions": 20, "lineWidth": 1,
                                "color": "#248eff", "position": [0, 0, 0], "rotation": [0, 0, 0],
                                "frameId": fx.WORLD}}}
        side.append("3D!vehicle")
    if fx.LOG_TOPIC in log.channels:
        panels["RosOut!events"] = {"searchTerms": [], "minLogLevel": 1, "topicToRender": fx.LOG_TOPIC}
        side.append("RosOut!events")
    for key, topic in (("metrics", METRICS_TOPIC), ("timing", "/hil/timing")):
        if topic in log.channels:
            panels[f"RawMessages!{key}"] = {"topicPath": topic, "diffTopicPath": "", "diffMethod": "custom",
                                            "diffEnabled": False, "showFullMessageForDiff": False,
                                            "expansion": "all"}
            side.append(f"RawMessages!{key}")
    mosaic = _split(plots) if not side else {"first": _split(plots), "second": _split(side),
                                             "direction": "row", "splitPercentage": 62}
    return {"configById": panels, "globalVariables": {}, "userNodes": {}, "linkedGlobalVariables": [],
            "playbackConfig": {"speed": 1}, "layout": mosaic, "bench": {"kind": kind, "log": log.path.name}}


def layout_paths(layout: dict) -> list[str]:
    """Every message path (``/topic.field``) and topic a layout refers to."""
    out = []
    for cfg in layout["configById"].values():
        out += [p["value"] for p in cfg.get("paths", [])]
        for key in ("topicPath", "topicToRender"):
            if cfg.get(key):
                out.append(cfg[key])
        out += list(cfg.get("topics", {}))
    return out
