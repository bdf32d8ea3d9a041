"""Field paths into nested messages: ``q[0]``, ``esc[2].esc_rpm``, ``pose.position.x``.

Usage: ``get(msg, parse("esc[2].esc_rpm"))``; ``flatten({"q": [1, 0]}) == {"q[0]": 1, "q[1]": 0}``;
``nest({"q[0]": 1, "q[1]": 0}) == {"q": [1, 0]}``.

A signal is ``TOPIC:PATH`` everywhere a signal name is accepted (``bench log plot/compare``,
``identify``, ``diagnose``).  The path syntax is the one PX4's ULog and pyulog use for flattened
fields (``accelerometer_m_s2[0]``, ``esc[0].esc_rpm``) and close to Foxglove's message paths
(``.q[0]``), so a name read in one tool is typed the same way in the other.
"""

from __future__ import annotations

import re

from bench.errors import DataError

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse(path: str) -> tuple:
    """``"esc[2].rpm"`` -> ``("esc", 2, "rpm")``; a :class:`DataError` for a malformed path."""
    tokens, pos = [], 0
    for m in _TOKEN.finditer(path):
        gap = path[pos:m.start()]
        if gap not in ("", ".") or (gap == "." and not tokens):
            break
        tokens.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    if pos != len(path) or not tokens or not isinstance(tokens[0], str):
        raise DataError(f"field path {path!r}: expected NAME, NAME[i] or NAME.SUB (e.g. q[0], "
                        f"esc[2].esc_rpm)")
    return tuple(tokens)


def text(tokens: tuple) -> str:
    """The path string of ``tokens`` (inverse of :func:`parse`)."""
    out = []
    for t in tokens:
        out.append(f"[{t}]" if isinstance(t, int) else (f".{t}" if out else t))
    return "".join(out)


_MISSING = object()


def get(obj, tokens: tuple, default=_MISSING):
    """The value at ``tokens`` in ``obj`` (dicts and lists); ``default`` or KeyError if absent."""
    for t in tokens:
        try:
            obj = obj[t]
        except (KeyError, IndexError, TypeError):
            if default is _MISSING:
                raise KeyError(text(tokens)) from None
            return default
    return obj


def flatten(obj, prefix: tuple = ()) -> dict[str, object]:
    """Leaf path -> value of a nested message (lists and dicts descended, in order)."""
    out: dict[str, object] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(flatten(v, prefix + (str(k),)))
    elif isinstance(obj, list) and prefix:
        for i, v in enumerate(obj):
            out.update(flatten(v, prefix + (i,)))
    elif prefix:
        out[text(prefix)] = obj
    return out


def nest(flat: dict[str, object]) -> dict:
    """Rebuild a nested message from leaf paths (lists for indices, dicts for names)."""
    root: dict = {}
    for path, value in flat.items():
        tokens = parse(path)
        node = root
        for here, nxt in zip(tokens[:-1], tokens[1:]):
            child = node[here] if _has(node, here) else None
            if child is None:
                child = [] if isinstance(nxt, int) else {}
                _put(node, here, child)
            node = child
        _put(node, tokens[-1], value)
    return root


def _has(node, key) -> bool:
    return key < len(node) and node[key] is not None if isinstance(node, list) else key in node


def _put(node, key, value) -> None:
    if isinstance(node, list):
        node.extend([None] * (key + 1 - len(node)))
    node[key] = value
