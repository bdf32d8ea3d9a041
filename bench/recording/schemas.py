"""Topic names and JSON Schemas of a bench recording (documented in the README, "Recording").

* Signal topics: ``/<block>/<group>`` for each entry of :attr:`Block.output_groups`, and
  ``/<block>`` for the outputs in no group.  Message: ``{"tick": int, "t_ns": int, <port>: number, ...}``
  with the ports in declaration order; each port's unit is in the schema's ``description`` and in
  the channel metadata ``units``.
* ``/bench/events``: ``{"tick", "t_ns", "kind", ...}``, one message per event (step, saturation
  on/off, fault, failsafe, run_aborted ...), extra fields free.
* ``/bench/metrics``: ``{"t_ns", "case", "verdict", "specs": [...], "metrics": {...}}`` as the case
  runner passes it, extra fields free.
* Raw topics written with :meth:`Recorder.write` (HIL CAN frames, serial bytes): schema inferred from
  the first message; ``bytes`` values are base64 strings (``contentEncoding: base64``, Foxglove's
  convention for binary data in JSON).
"""

from __future__ import annotations

import base64

import orjson

EVENTS_TOPIC = "/bench/events"
METRICS_TOPIC = "/bench/metrics"
SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"

_TICK = {"type": "integer", "description": "master tick k (t = k*h)"}
_T_NS = {"type": "integer", "description": "simulation time t = k*h [ns]"}


def signal_topics(block) -> list[tuple[str, tuple[str, ...]]]:
    """``[(topic, (port, ...)), ...]`` for one block's outputs (groups first, then the rest)."""
    names = [p.name for p in block.outputs]
    grouped: set[str] = set()
    out = []
    for suffix, ports in (block.output_groups or {}).items():
        ports = tuple(p for p in ports if p in names)
        if ports:
            out.append((f"/{block.name}/{suffix}", ports))
            grouped.update(ports)
    rest = tuple(n for n in names if n not in grouped)
    if rest:
        out.append((f"/{block.name}", rest))
    return out


def signal_schema(topic: str, fields: list[tuple[str, str]]) -> dict:
    """JSON Schema of a signal topic; ``fields`` is ``[(port, unit), ...]``."""
    props = {"tick": _TICK, "t_ns": _T_NS}
    for name, unit in fields:
        props[name] = {"type": "number", "description": f"unit: {unit}"}
    return {"title": topic, "type": "object", "properties": props,
            "required": list(props), "additionalProperties": False}


EVENT_SCHEMA = {
    "title": EVENTS_TOPIC, "type": "object",
    "properties": {"tick": _TICK, "t_ns": _T_NS,
                   "kind": {"type": "string",
                            "description": "step, saturation_on, saturation_off, fault, failsafe, ..."}},
    "required": ["t_ns", "kind"], "additionalProperties": True,
}

METRICS_SCHEMA = {
    "title": METRICS_TOPIC, "type": "object",
    "properties": {
        "t_ns": _T_NS,
        "case": {"type": "string"},
        "verdict": {"type": "string", "description": "pass or fail"},
        "specs": {"type": "array", "items": {"type": "object", "properties": {
            "name": {"type": "string"}, "metric": {"type": "string"}, "value": {},
            "limit": {}, "verdict": {"type": "string"}}}},
        "metrics": {"type": "object"},
    },
    "required": ["t_ns"], "additionalProperties": True,
}


def _json_type(value) -> dict:
    if isinstance(value, bool):
        return {"type": "boolean"}
    if isinstance(value, int):
        return {"type": "integer"}
    if isinstance(value, float):
        return {"type": "number"}
    if isinstance(value, str):
        return {"type": "string"}
    if isinstance(value, (bytes, bytearray, memoryview)):
        return {"type": "string", "contentEncoding": "base64"}
    if isinstance(value, (list, tuple)):
        return {"type": "array"}
    if isinstance(value, dict):
        return {"type": "object"}
    if hasattr(value, "dtype"):  # numpy scalar or array
        kind = value.dtype.kind
        if getattr(value, "ndim", 0):
            return {"type": "array"}
        return {"type": "integer"} if kind in "iu" else {"type": "boolean"} if kind == "b" else {"type": "number"}
    return {}


def inferred_schema(topic: str, sample: dict) -> dict:
    """A permissive schema for a raw topic from its first message ``sample``."""
    props = {k: _json_type(v) for k, v in sample.items()}
    return {"title": topic, "type": "object", "properties": props, "additionalProperties": True}


def _default(obj):
    if isinstance(obj, (bytes, bytearray, memoryview)):
        return base64.b64encode(bytes(obj)).decode("ascii")
    if hasattr(obj, "__fspath__"):
        return str(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    raise TypeError(f"cannot record a {type(obj).__name__} in a JSON message")


_OPTS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def dumps(obj) -> bytes:
    """JSON-encode one message (numpy values, bytes as base64, paths as strings)."""
    return orjson.dumps(obj, default=_default, option=_OPTS)


def dumps_schema(schema: dict) -> bytes:
    """Schema bytes (stable key order so files are reproducible)."""
    return orjson.dumps(schema)
