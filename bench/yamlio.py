"""YAML in, validated models out, with ``file:line`` in every error.

:func:`load_yaml` uses a safe loader that remembers the line of every mapping key and list item
(:class:`LocDict`, :class:`LocList`); :func:`validate` runs a pydantic model and turns *all* its
errors into one :class:`~bench.errors.ValidationErrors`, each line naming the file, the line, the
field path, what was expected and what was found, and for unknown keys the nearest valid key.
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any

import yaml

from bench.errors import ConfigError, ValidationErrors


class LocDict(dict):
    """A dict that knows the 1-based line of itself (``line``) and of each key (``lines``)."""

    line: int | None = None
    lines: dict


class LocList(list):
    """A list that knows its own line and the line of each item."""

    line: int | None = None
    lines: list


# libyaml's parser when PyYAML has it (about 10x faster; the marks it gives are the same), else the
# pure-Python one; both with the safe constructor below
class _Loader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    pass


def _construct_mapping(loader, node, deep=False):
    loader.flatten_mapping(node)
    d = LocDict()
    d.line = node.start_mark.line + 1
    d.lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise ConfigError(f"line {key_node.start_mark.line + 1}: mapping key must be a scalar")
        if key in d:
            raise ConfigError(f"line {key_node.start_mark.line + 1}: duplicate key {key!r}")
        d[key] = loader.construct_object(value_node, deep=True)
        d.lines[key] = key_node.start_mark.line + 1
    return d


def _construct_sequence(loader, node, deep=False):
    lst = LocList(loader.construct_object(child, deep=True) for child in node.value)
    lst.line = node.start_mark.line + 1
    lst.lines = [child.start_mark.line + 1 for child in node.value]
    return lst


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)


def load_yaml_text(text: str, *, source: str = "<string>") -> Any:
    """Parse YAML ``text`` with line tracking; errors name ``source`` and the line."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark else ""
        raise ConfigError(f"{source}{line}: not valid YAML: {exc.problem or exc}") from None
    except yaml.YAMLError as exc:  # e.g. a reader error on binary data: one line, not PyYAML's two
        raise ConfigError(f"{source}: not valid YAML: {' '.join(str(exc).split())}") from None
    except (ValueError, TypeError, RecursionError) as exc:
        raise ConfigError(f"{source}: not valid YAML: {exc}") from None


def load_yaml(path: str | Path) -> Any:
    """Read and parse a YAML file with line tracking.

    Raises
    ------
    ConfigError
        Missing/unreadable file, not UTF-8, or not YAML (with the line).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{p}: file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: expected a YAML file, got a directory") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: expected UTF-8 YAML text, got binary data") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror}") from None
    return load_yaml_text(text, source=str(p))


def line_of(data: Any, loc: tuple) -> int | None:
    """Best line for a pydantic error location within line-tracked ``data``."""
    line = getattr(data, "line", None)
    node = data
    for part in loc:
        if isinstance(node, LocDict) and part in node:
            line = node.lines.get(part, line)
            node = node[part]
        elif isinstance(node, LocList) and isinstance(part, int) and 0 <= part < len(node):
            line = node.lines[part]
            node = node[part]
        else:
            # pydantic inserts union/tag names into loc: skip them
            continue
        if getattr(node, "line", None) and not isinstance(node, (LocDict, LocList)):
            line = node.line
    return line


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _fields_at(model, loc: tuple) -> list[str]:
    """Field names valid at the parent of ``loc`` (for 'did you mean')."""
    from pydantic import BaseModel

    cls = model
    for part in loc[:-1]:
        if not (isinstance(cls, type) and issubclass(cls, BaseModel)):
            return []
        f = cls.model_fields.get(part)
        if f is None:
            return []
        ann = f.annotation
        cls = _first_model(ann)
    if isinstance(cls, type) and issubclass(cls, BaseModel):
        return list(cls.model_fields)
    return []


def _first_model(ann):
    from typing import get_args

    from pydantic import BaseModel

    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in get_args(ann):
        m = _first_model(arg)
        if m is not None:
            return m
    return None


def _nearest_key(key: str, valid: list[str]) -> str | None:
    """The valid key the user most likely meant: one it abbreviates (``ixx`` -> ``ixx_kg_m2``),
    else a close spelling; ``None`` rather than a far-fetched guess."""
    prefixed = [v for v in valid if v.startswith(key) or key.startswith(v)]
    if len(key) >= 2 and prefixed:
        return min(prefixed, key=len)
    match = difflib.get_close_matches(key, valid, n=1, cutoff=0.6)
    return match[0] if match else None


def format_errors(exc, *, source: str, data: Any, model=None) -> list[str]:
    """One line per pydantic error: ``file:line: field: expected ..., got ...``."""
    out = []
    for err in exc.errors():
        loc = tuple(p for p in err["loc"])
        path = ".".join(str(p) for p in loc if not (isinstance(p, str) and p.startswith("function-")))
        line = line_of(data, loc)
        where = f"{source}:{line}" if line else source
        typ = err["type"]
        if typ == "extra_forbidden":
            valid = _fields_at(model, loc) if model is not None else []
            match = _nearest_key(str(loc[-1]), valid)
            hint = f" (did you mean {match!r}?)" if match else ""
            out.append(f"{where}: unknown key {path!r}{hint}")
        elif typ == "missing":
            out.append(f"{where}: missing required key {path!r}")
        else:
            msg = err["msg"]
            got = _describe(err.get("input"))
            out.append(f"{where}: {path or 'document'}: {msg}, got {got}")
    return out


def validate(model, data: Any, *, source: str, lines_from: Any = None):
    """Validate ``data`` against pydantic ``model``; raise all problems at once with lines.

    Parameters
    ----------
    model : type[pydantic.BaseModel]
    data : Any
        Parsed YAML (ideally from :func:`load_yaml`, for line numbers).
    source : str
        File name used in messages.
    lines_from : Any, optional
        Line-tracked document to take lines from when ``data`` is a merged copy of it.
    """
    from pydantic import ValidationError

    if data is None:
        raise ConfigError(f"{source}: expected a mapping of keys, got an empty document")
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of keys, got {type(data).__name__}")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        lines = lines_from if lines_from is not None else data
        problems = format_errors(exc, source=source, data=lines, model=model)
        unknown = sum(e["type"] == "extra_forbidden" and len(e["loc"]) == 1 for e in exc.errors())
        kind = _other_kind(data, model) if unknown >= 3 else None
        if kind:
            problems.insert(0, f"{source}: every key is a key of a {kind} file: is this the wrong "
                               f"file? (`bench schema {kind}` describes that kind)")
        raise ValidationErrors(problems, what=source) from None


def _other_kind(data: dict, model) -> str | None:
    """The bench file kind whose top-level keys cover all of ``data``'s, other than ``model``."""
    import importlib

    from bench.schema_commands import KINDS

    keys = {k for k in data if isinstance(k, str)}
    for kind, (module, attr) in KINDS.items():
        try:
            other = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError):
            continue
        if other is not model and keys and keys <= set(other.model_fields):
            return kind
    return None
