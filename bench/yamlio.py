"""YAML in, validated models out, with ``file:line`` in every error.

Usage::

    data = load_yaml("cases/roll_lqg.yaml")                 # LocDict: values plus their lines
    case = validate(Case, data, source="cases/roll_lqg.yaml")  # every problem at once, file:line

:func:`load_yaml` uses a safe loader that remembers the line of every mapping key and list item
(:class:`LocDict`, :class:`LocList`); :func:`validate` runs a pydantic model and turns *all* its
errors into one :class:`~bench.errors.ValidationErrors`, each line naming the file, the line, the
field path, what was expected and what was found, and for unknown keys the nearest valid key.

Every file bench reads is untrusted, so the loader bounds what a document may cost *before* it is
built: at most :data:`MAX_BYTES` of text and :data:`MAX_NODES` nodes counted with every alias
expanded (a "billion laughs" file is refused after parsing, before any expansion), no recursive
alias, every float finite, every integer within 64 bits, no NUL character in a string.  Field
ranges are declared with :func:`bounded` / :func:`bounded_int`
(pydantic types that also write the range into ``bench schema``) or checked with
:func:`in_range` for values read outside pydantic.

Decisions
---------
The limits are ours: 16 MiB and a million expanded nodes are 100x the largest file bench ships
(a controller or case file is a few hundred nodes; a recorded table a few hundred thousand).
Messages describe values with :func:`describe` (a bounded ``repr``) so an error never expands a
huge or shared value.
"""

from __future__ import annotations

import importlib
import math
import re
import reprlib
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Annotated, Any

import yaml
from pydantic import AfterValidator, Field

from bench.errors import ConfigError, ValidationErrors, closest

#: largest YAML text accepted [bytes]
MAX_BYTES = 16 * 1024 * 1024
#: largest document accepted, in nodes with every alias expanded
MAX_NODES = 1_000_000
#: integers beyond a signed 64-bit value are refused (no physical count or seed needs more)
MAX_INT = 2**63 - 1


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


def _construct_float(loader, node):
    value = yaml.constructor.SafeConstructor.construct_yaml_float(loader, node)
    if not math.isfinite(value):
        raise ConfigError(f"line {node.start_mark.line + 1}: expected a finite number, "
                          f"got {describe(node.value)}")
    return value


def _construct_int(loader, node):
    digits = str(node.value).replace("_", "").lstrip("+-0")
    if len(digits) > 40:  # cheaper than converting (and Python's 4300-digit limit) to refuse
        raise ConfigError(f"line {node.start_mark.line + 1}: expected an integer within 64 bits, "
                          f"got {describe(node.value)}")
    value = yaml.constructor.SafeConstructor.construct_yaml_int(loader, node)
    if abs(value) > MAX_INT:
        raise ConfigError(f"line {node.start_mark.line + 1}: expected an integer within 64 bits, "
                          f"got {describe(node.value)}")
    return value


def _construct_str(loader, node):
    value = yaml.constructor.SafeConstructor.construct_yaml_str(loader, node)
    if "\x00" in value:
        raise ConfigError(f"line {node.start_mark.line + 1}: text contains a NUL character: "
                          f"{describe(value)}")
    return value


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)
_Loader.add_constructor("tag:yaml.org,2002:float", _construct_float)
_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)
_Loader.add_constructor("tag:yaml.org,2002:str", _construct_str)
# YAML 1.2 / JSON floats without a dot (``1e-3``, ``2E5``) are numbers, not text, as users expect
# (PyYAML's YAML 1.1 resolver reads them as strings, which pydantic would then parse unchecked)
_Loader.add_implicit_resolver("tag:yaml.org,2002:float",
                              re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"),
                              list("-+0123456789"))


def _expanded_nodes(root, limit: int) -> int:
    """Nodes of the document with every alias expanded (an alias re-uses its anchor's node
    object), counted without expanding anything; stops early above ``limit``.

    Raises
    ------
    ConfigError
        A recursive alias (a node that contains itself).
    """
    size: dict[int, int] = {}
    stack = [(root, False)]
    on_path: set[int] = set()
    while stack:
        node, done = stack.pop()
        key = id(node)
        children = node.value if isinstance(node, yaml.SequenceNode) else \
            [n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode) else []
        if done:
            on_path.discard(key)
            size[key] = min(limit + 1, 1 + sum(size[id(c)] for c in children))
            continue
        if key in size:
            continue
        if key in on_path:
            raise ConfigError(f"line {node.start_mark.line + 1}: recursive alias (a node that "
                              f"contains itself)")
        on_path.add(key)
        stack.append((node, True))
        for c in children:
            if id(c) in on_path:
                raise ConfigError(f"line {c.start_mark.line + 1}: recursive alias (a node that "
                                  f"contains itself)")
            if id(c) not in size:
                stack.append((c, False))
    return size[id(root)]


#: parsed documents by their text, most recently used last (see :func:`load_yaml_text`)
_PARSED: OrderedDict[str, Any] = OrderedDict()
_PARSED_LOCK = threading.Lock()
_MISSING = object()
#: documents kept, and the longest text kept [characters]: cases, controllers, vehicles and spec
#: tables are a few kB; a recorded table is read once
PARSED_KEPT, PARSED_MAX_CHARS = 64, 64 * 1024


def load_yaml_text(text: str, *, source: str = "<string>") -> Any:
    """Parse YAML ``text`` with line tracking; errors name ``source`` and the line.

    A text parsed before in this process is not parsed again: the caller gets a fresh copy of
    the document it gave (a regression reads each vehicle, controller, case and spec table
    file 3-6 times: 369 parses for the 22 shipped cases, 4 % of its CPU).  Keyed by the text
    itself, so an edited file is parsed again whatever its size or time stamp; a text that
    fails is never kept, and fails again with the ``source`` of that call.

    Raises
    ------
    ConfigError
        Not YAML, over the size or alias budget (see the module docstring), a non-finite float,
        an integer beyond 64 bits or a NUL character.
    """
    if len(text) > MAX_BYTES:
        raise ConfigError(f"{source}: expected a YAML file of at most {MAX_BYTES // 2**20} MiB, "
                          f"got {len(text) / 2**20:.0f} MiB")
    with _PARSED_LOCK:
        kept = _PARSED.get(text, _MISSING)
        if kept is not _MISSING:
            _PARSED.move_to_end(text)
    if kept is not _MISSING:
        return _copy(kept, {})
    doc = _parse(text, source)
    if len(text) <= PARSED_MAX_CHARS:
        kept = _copy(doc, {})  # apart from the caller's document, which it may change
        with _PARSED_LOCK:
            _PARSED[text] = kept
            if len(_PARSED) > PARSED_KEPT:
                _PARSED.popitem(last=False)
    return doc


def _copy(node: Any, memo: dict) -> Any:
    """A copy of a parsed document: new mappings, lists and sets (with their lines), the same
    immutable scalars (str, int, float, bool, None, bytes, dates, tuples of them); a node
    shared through a YAML alias stays shared in the copy."""
    if isinstance(node, set):
        return set(node)
    if not isinstance(node, (dict, list)):
        return node
    done = memo.get(id(node))
    if done is not None:
        return done
    if isinstance(node, dict):
        out = LocDict() if isinstance(node, LocDict) else {}
        memo[id(node)] = out
        out.update((k, _copy(v, memo)) for k, v in node.items())
    else:
        out = LocList() if isinstance(node, LocList) else []
        memo[id(node)] = out
        out.extend(_copy(v, memo) for v in node)
    for attr, value in getattr(node, "__dict__", {}).items():  # LocDict/LocList: line, lines
        setattr(out, attr, value.copy() if isinstance(value, (dict, list)) else value)
    return out


def _parse(text: str, source: str) -> Any:
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        n = _expanded_nodes(node, MAX_NODES)
        if n > MAX_NODES:
            raise ConfigError(f"{source}: aliases expand the document beyond {MAX_NODES:,} nodes "
                              f"(an alias bomb?); refused before expanding it")
        return loader.construct_document(node)
    except ConfigError as exc:
        msg = str(exc)
        if msg.startswith("line ") and ":" in msg:  # "line 3: ..." -> "file:3: ..."
            line, _, rest = msg[5:].partition(":")
            raise ConfigError(f"{source}:{line}:{rest}") from None
        raise ConfigError(f"{source}: {msg}") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark else ""
        raise ConfigError(f"{source}{line}: not valid YAML: {exc.problem or exc}") from None
    except yaml.YAMLError as exc:  # e.g. a reader error on binary data: one line, not PyYAML's two
        raise ConfigError(f"{source}: not valid YAML: {' '.join(str(exc).split())}") from None
    except (ValueError, TypeError, RecursionError) as exc:
        raise ConfigError(f"{source}: not valid YAML: {describe(str(exc))}") from None
    finally:
        loader.dispose()


def load_yaml(path: str | Path) -> Any:
    """Read and parse a YAML file with line tracking.

    Raises
    ------
    ConfigError
        Missing/unreadable file, not UTF-8, or not YAML (with the line).
    """
    p = Path(path)
    try:
        if p.stat().st_size > MAX_BYTES:  # refuse before reading it
            raise ConfigError(f"{p}: expected a YAML file of at most {MAX_BYTES // 2**20} MiB, "
                              f"got {p.stat().st_size / 2**20:.0f} MiB")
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


_REPR = reprlib.Repr()  # Python 3.11's Repr takes no keyword arguments
_REPR.maxlevel, _REPR.maxdict, _REPR.maxlist, _REPR.maxtuple, _REPR.maxset = 2, 4, 4, 4, 4
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = 50, 50, 40


def describe(value: Any) -> str:
    """A short ``repr`` of ``value`` for a message: bounded in depth and length, so describing a
    huge or alias-shared value never expands it (at most ~80 characters)."""
    text = _REPR.repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


# -- ranges -----------------------------------------------------------------------------------
def as_float(name: str, value, *, expected: str = "a number") -> float:
    """``value`` as a float (a bool is not a number), else :class:`ConfigError`
    ``"name: expected <expected>, got <value>"``; NaN and infinities pass (the caller bounds them)."""
    if isinstance(value, bool):
        raise ConfigError(f"{name}: expected {expected}, got {describe(value)}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(f"{name}: expected {expected}, got {describe(value)}") from None


def _range_text(low, high, unit: str, low_open: bool, high_open: bool) -> str:
    lo = "" if low is None else f"{'>' if low_open else '>='} {low:g}"
    hi = "" if high is None else f"{'<' if high_open else '<='} {high:g}"
    u = f" {unit}" if unit else ""
    if lo and hi:
        return f"a number {lo} and {hi}{u}"
    return f"a number {lo or hi}{u}" if (lo or hi) else "a finite number"


def in_range(name: str, value, low: float | None = None, high: float | None = None, *,
             unit: str = "", low_open: bool = False, high_open: bool = False) -> float:
    """``value`` as a finite float within the range, else :class:`ConfigError` naming ``name``.

    Usage: ``delay = in_range("delay_s", v, 0, 10, unit="s")`` for a number read outside
    pydantic (block parameters, CSV cells, CLI values).

    Parameters
    ----------
    name : str
        What the value is (field, column or ``file:line: field``); starts the message.
    low, high : float, optional
        Bounds (inclusive unless ``low_open`` / ``high_open``); ``None``: unbounded side.
    unit : str
        Unit written after the bounds.
    """
    expected = _range_text(low, high, unit, low_open, high_open)
    v = as_float(name, value, expected=expected)
    if not math.isfinite(v) or (low is not None and (v <= low if low_open else v < low)) \
            or (high is not None and (v >= high if high_open else v > high)):
        raise ConfigError(f"{name}: expected {expected}, got {describe(value)}")
    return v


def _range_check(low, high, unit, low_open, high_open):
    expected = _range_text(low, high, unit, low_open, high_open)

    def check(v):
        if (low is not None and (v <= low if low_open else v < low)) or \
                (high is not None and (v >= high if high_open else v > high)):
            raise ValueError(f"expected {expected}")
        return v

    return check


def _schema_range(low, high, unit, low_open, high_open) -> dict:
    out = {"unit": unit} if unit else {}
    if low is not None:
        out["exclusiveMinimum" if low_open else "minimum"] = low
    if high is not None:
        out["exclusiveMaximum" if high_open else "maximum"] = high
    return out


def bounded(low: float | None, high: float | None, unit: str = "", *, low_open: bool = False,
            high_open: bool = False):
    """A pydantic float type that is finite and within ``[low, high]`` (the documented range).

    Usage::

        class Watchdog(BaseModel):
            timeout_s: bounded(0.001, 1.0, "s") = 0.1        # 1 ms .. 1 s
            gain: bounded(0, None, low_open=True) = 1.0       # > 0, finite

    A value outside gives ``file:line: timeout_s: expected a number >= 0.001 and <= 1 s, got
    inf`` through :func:`validate`; ``bench schema`` shows ``minimum``/``maximum`` and ``unit``.
    ``Field(...)`` on the field adds a default and description as usual.

    Parameters
    ----------
    low, high : float or None
        Bounds, inclusive unless ``low_open`` / ``high_open``; ``None``: that side unbounded
        (the value must still be finite).
    unit : str
        Unit of the value, shown in messages and the schema.
    """
    return Annotated[float, Field(allow_inf_nan=False,
                                  json_schema_extra=_schema_range(low, high, unit, low_open,
                                                                  high_open)),
                     AfterValidator(_range_check(low, high, unit, low_open, high_open))]


def bounded_int(low: int | None, high: int | None, unit: str = ""):
    """A pydantic integer type within ``[low, high]`` (see :func:`bounded`)."""
    return Annotated[int, Field(json_schema_extra=_schema_range(low, high, unit, False, False)),
                     AfterValidator(_range_check(low, high, unit, False, False))]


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


_SCALAR_TAGS = {"float", "int", "str", "bool", "none", "dict", "list", "tuple", "set"}
#: error types that only say "this union branch is of another type"
_BRANCH_MISMATCH = ("literal_error", "model_type", "dict_type", "list_type", "tuple_type",
                    "string_type", "float_type", "float_parsing", "int_type", "int_parsing",
                    "bool_type", "bool_parsing", "none_required", "is_instance_of")


def _is_union_tag(part) -> bool:
    """Whether a pydantic ``loc`` part names a union branch (``float``, ``literal['paper']``,
    ``function-after[...]``, a model class name) rather than a key."""
    if not isinstance(part, str):
        return False
    return ("[" in part or "(" in part or part.startswith("function-") or part in _SCALAR_TAGS
            or (part[:1].isupper() and any(c.islower() for c in part)))


def _key_path(data: Any, loc: tuple, names_a_key: bool) -> tuple:
    """``loc`` without pydantic's union-branch tags: a part that indexes into ``data`` is a key,
    so is the last part of an unknown/missing-key error; any other part is dropped when it looks
    like a tag (``float``, ``literal['paper']``, ``SpecRow``)."""
    out, node = [], data
    for i, part in enumerate(loc):
        if isinstance(node, dict) and part in node:
            out.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(part)
            node = node[part]
        elif (names_a_key and i == len(loc) - 1) or not _is_union_tag(part):
            out.append(part)
            node = None
    return tuple(out)


def format_errors(exc, *, source: str, data: Any, model=None) -> list[str]:
    """One line per problem: ``file:line: field: expected ..., got ...``.

    The errors pydantic gives for each branch of a union (``float | Literal['paper']``) are one
    problem: the branch whose type matches the value speaks for it (or all branches, joined).
    """
    groups: dict[tuple, list[dict]] = {}
    for err in exc.errors():
        key = _key_path(data, tuple(err["loc"]), err["type"] in ("extra_forbidden", "missing"))
        groups.setdefault((key, err["type"] in ("extra_forbidden", "missing")), []).append(err)
    out = []
    for (key, _), errs in groups.items():
        if len(errs) > 1:
            specific = [e for e in errs if e["type"] not in _BRANCH_MISMATCH]
            errs = specific or errs
        err = errs[0]
        loc = tuple(err["loc"])
        path = ".".join(str(p) for p in key)
        line = line_of(data, loc)
        where = f"{source}:{line}" if line else source
        typ = err["type"]
        if typ == "extra_forbidden":
            valid = _fields_at(model, key) if model is not None else []
            match = closest(str(key[-1]), valid)
            hint = f" (did you mean {match!r}?)" if match else ""
            out.append(f"{where}: unknown key {path!r}{hint}")
        elif typ == "missing":
            out.append(f"{where}: missing required key {path!r}")
        else:
            msgs = list(dict.fromkeys(e["msg"].removeprefix("Value error, ") for e in errs))
            got = describe(err.get("input"))
            out.append(f"{where}: {path or 'document'}: {'; or '.join(msgs)}, got {got}")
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
    lines = lines_from if lines_from is not None else data
    try:
        result = model.model_validate(data)
    except ValidationError as exc:
        problems = format_errors(exc, source=source, data=lines, model=model)
        unknown = sum(e["type"] == "extra_forbidden" and len(e["loc"]) == 1 for e in exc.errors())
        kind = other_kind(data, model) if unknown >= 3 else None
        if kind:
            problems.insert(0, f"{source}: every key is a key of a {kind} file: is this the wrong "
                               f"file? (`bench schema {kind}` describes that kind)")
        raise ValidationErrors(problems, what=source) from None
    bad = list(_non_finite(result, ()))
    if bad:  # e.g. the text "1e400" that pydantic parsed to inf
        raise ValidationErrors([f"{source}:{line_of(lines, loc) or '?'}: "
                                f"{'.'.join(map(str, loc))}: expected a finite number, got {v!r}"
                                for loc, v in bad], what=source)
    return result


def _non_finite(obj, loc: tuple):
    """``(loc, value)`` of every non-finite float inside a validated model."""
    from pydantic import BaseModel

    if isinstance(obj, float):
        if not math.isfinite(obj):
            yield loc, obj
    elif isinstance(obj, BaseModel):
        for name in type(obj).model_fields:
            yield from _non_finite(getattr(obj, name), loc + (name,))
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _non_finite(v, loc + (k,))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            yield from _non_finite(v, loc + (i,))


#: the bench file kinds: kind -> (module, pydantic model), named as strings (imported on use)
FILE_KINDS = {
    "case": ("bench.cases.schema", "Case"),
    "controller": ("bench.control.config", "ControllerFile"),
    "model": ("bench.plants.cards", "ModelCard"),
    "system": ("bench.cosim.yaml_system", "SystemFile"),
    "specs": ("bench.cases.specs", "SpecTable"),
    "vehicle": ("bench.vehicle", "VehicleParams"),
}


def other_kind(data: dict, model) -> str | None:
    """The bench file kind whose top-level keys cover all of ``data``'s, other than ``model``."""
    keys = {k for k in data if isinstance(k, str)}
    for kind, (module, attr) in FILE_KINDS.items():
        try:
            other = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError):
            continue
        if other is not model and keys and keys <= set(other.model_fields):
            return kind
    return None
