"""Synthesised gains kept on disk between runs: a run reuses what an earlier run designed.

Usage::

    from bench.control.gains_cache import cached

    K, poles = cached("lqr", (A, B, Q, R), lambda: solve(A, B, Q, R))

``cached(what, inputs, compute)`` returns ``compute()``'s arrays, from the cache when the same
synthesis ran before.  :mod:`bench.control.design` caches its Riccati solutions this way and
:mod:`bench.control.compensator` its discretisations (which need python-control: 1.5-1.9 s of
import here, against 0.2 s for the simulation of a test case); :mod:`bench.control.lq` its delay
predictor (a ZOH model), so that a run with every entry cached imports no scipy.linalg.

Decisions
---------
*Keyed by content.*  The key is the SHA-256 of everything the result depends on: ``what``, the
numbers the synthesis reads (weights, the design model built from the vehicle, the rate -- an
edited controller file or vehicle changes them), the source file of ``compute`` (an edit of the
synthesis code), and the versions of numpy, scipy and of any library named in ``libraries``.  A
stale entry is therefore never found, only orphaned; nothing has to be invalidated.

*Plain data.*  An entry is a JSON file of float arrays with its key inside: it is parsed, never
unpickled or executed.  Anything unexpected -- unreadable, too large, not JSON, another key or
format, inconsistent shapes, non-finite numbers -- is a miss: the gains are synthesised again and
the file rewritten.  JSON floats round-trip exactly, so a hit returns the very arrays ``compute``
returned.

*Where.*  ``bench.resources.cache_dir("gains")``: ``$BENCH_CACHE_DIR/gains`` when set, else the
user's cache (``$XDG_CACHE_HOME/bench/gains`` or ``~/.cache/bench/gains``), never beside the
package.  A cache that cannot be created or written is skipped (it is a shortcut, not a result);
writes go to a temporary file renamed into place, so parallel workers never read half an entry.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import scipy

from bench.resources import cache_dir

#: format tag inside every entry; a change of layout changes it (and so every key)
FORMAT = "bench-gains/1"
#: an entry larger than this is not one of ours [bytes]
MAX_BYTES = 1 << 20


def cached(what: str, inputs: Sequence, compute: Callable[[], Sequence[np.ndarray]], *,
           libraries: Sequence[str] = ()) -> tuple[np.ndarray, ...]:
    """``compute()``'s arrays, read from the cache when these inputs were synthesised before.

    Parameters
    ----------
    what : str
        Name of the synthesis (``"lqr"``, ``"c2d"``): part of the key and of the entry.
    inputs : sequence
        Everything the result depends on: arrays, numbers, strings (or sequences of them).
    compute : callable
        Returns the arrays (real or complex; any shapes).  Its source file is part of the key.
    libraries : sequence of str
        Distributions besides numpy and scipy whose version the result depends on
        (``"control"``): read from their metadata, not imported.

    Returns
    -------
    tuple of ndarray
    """
    key = _key(what, inputs, compute.__code__.co_filename, tuple(libraries))

    def fresh():
        # C order, as a parsed entry has: a transposed gain multiplies in another summation
        # order, and a cold run would then differ from a warm one in the last digits
        return tuple(np.asarray(a, order="C") for a in compute())

    try:
        path = cache_dir("gains") / f"{what}-{key[:32]}.json"
    except OSError:  # no usable cache folder: synthesise every time
        return fresh()
    hit = _read(path, key)
    if hit is not None:
        return hit
    arrays = fresh()
    _write(path, key, what, arrays)
    return arrays


# -- the key --------------------------------------------------------------------------------------
def _key(what: str, inputs, source: str, libraries: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for part in (FORMAT, what, _source_digest(source), np.__version__, scipy.__version__,
                 *(f"{name}={_version(name)}" for name in libraries)):
        h.update(part.encode() + b"\0")
    _feed(h, inputs)
    return h.hexdigest()


def _feed(h, value) -> None:
    """Hash ``value`` exactly: type, shape and the bytes of every number."""
    if isinstance(value, str):
        h.update(b"s" + value.encode() + b"\0")
    elif isinstance(value, (list, tuple)) and any(isinstance(v, (str, list, tuple, np.ndarray))
                                                  for v in value):
        h.update(b"(%d" % len(value))
        for v in value:
            _feed(h, v)
    else:
        a = np.asarray(value)
        a = a.astype(complex if np.iscomplexobj(a) else float)
        h.update(b"a" + str(a.dtype).encode() + repr(a.shape).encode() + np.ascontiguousarray(a).tobytes())


@lru_cache(maxsize=None)
def _source_digest(filename: str) -> str:
    try:
        return hashlib.sha256(Path(filename).read_bytes()).hexdigest()
    except OSError:
        return filename  # no source file (frozen): the name and the versions still key it


@lru_cache(maxsize=None)
def _version(name: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return "absent"


# -- entries ----------------------------------------------------------------------------------------
def _read(path: Path, key: str) -> tuple[np.ndarray, ...] | None:
    """The arrays of the entry at ``path`` if it is a well-formed entry for ``key``, else None."""
    try:
        if path.stat().st_size > MAX_BYTES:
            return None
        doc = json.loads(path.read_bytes())
        if not (isinstance(doc, dict) and doc.get("format") == FORMAT and doc.get("key") == key):
            return None
        return tuple(_array(a) for a in doc["arrays"])
    except (OSError, ValueError, TypeError, KeyError, AttributeError, RecursionError):
        return None


def _array(d: dict) -> np.ndarray:
    shape = tuple(d["shape"])
    if not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape):
        raise ValueError("shape")
    real = np.array(d["real"], dtype=float)
    imag = np.array(d["imag"], dtype=float) if "imag" in d else None
    size = int(np.prod(shape, dtype=np.int64))
    if real.ndim != 1 or real.size != size or (imag is not None and imag.shape != real.shape):
        raise ValueError("size")
    if not np.isfinite(real).all() or (imag is not None and not np.isfinite(imag).all()):
        raise ValueError("finite")
    return (real if imag is None else real + 1j * imag).reshape(shape)


def _write(path: Path, key: str, what: str, arrays: tuple[np.ndarray, ...]) -> None:
    doc = {"format": FORMAT, "key": key, "what": what, "arrays": []}
    for a in arrays:
        entry = {"shape": list(a.shape), "real": np.real(a).astype(float).ravel().tolist()}
        if np.iscomplexobj(a):
            entry["imag"] = np.imag(a).astype(float).ravel().tolist()
        doc["arrays"].append(entry)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(doc, f, allow_nan=False)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except (OSError, ValueError):  # read-only or full cache, non-finite gains: just not kept
        pass
