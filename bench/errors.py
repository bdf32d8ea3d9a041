"""One error tree for the whole bench.

Usage: ``raise ConfigError(f"{where(path, line)}: delay_s: expected a number >= 0, got -1")``;
``nearest(word, choices)`` gives the ``" (did you mean 'x'?)"`` tail.

Every message says *what* went wrong, *where* (``file:line``, ``block.port`` or a field path),
what was *expected* and what was *got*.  The CLI turns any :class:`BenchError` into one line on
stderr and exit code 2; a traceback reaching a user is a bug.

Decisions
---------
Each subclass also inherits the matching builtin (``ConfigError`` is a ``ValueError``,
``HardwareError`` an ``OSError`` ...), so callers and libraries that catch the builtin keep working.
"""

from __future__ import annotations

import difflib


def closest(word: str, choices) -> str | None:
    """The choice a user most likely meant by ``word``, or ``None`` rather than a far-fetched guess.

    The same name in another case first, then the one ``word`` abbreviates (``ixx`` ->
    ``ixx_kg_m2``), then the closest spelling (difflib ratio >= 0.6), then the longest choice
    ``word`` starts with (``delay_s_roll`` -> ``delay_s``).
    """
    choices = [str(c) for c in choices]
    same = [c for c in choices if c.lower() == word.lower()]
    if same:
        return same[0]
    abbreviated = [c for c in choices if c.startswith(word)]
    if len(word) >= 2 and abbreviated:
        return min(abbreviated, key=len)
    match = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    if match:
        return match[0]
    extended = [c for c in choices if len(c) >= 2 and word.startswith(c)]
    return max(extended, key=len) if extended else None


def nearest(word: str, choices) -> str:
    """``" (did you mean 'x'?)"`` for :func:`closest`, or ``""``: the tail of an error message."""
    match = closest(word, choices)
    return f" (did you mean {match!r}?)" if match else ""


class BenchError(Exception):
    """Base of every error the bench raises on purpose."""

    exit_code = 2


class ConfigError(BenchError, ValueError):
    """A YAML/JSON/CLI input is malformed or inconsistent."""


class ValidationErrors(ConfigError):
    """Several problems found at once (the whole system is validated before t = 0).

    One problem is one line (the problem itself); several are a head line ``what: N problems``
    and one indented line per problem, each naming its own location (at most
    :attr:`MAX_LISTED`: then the head says ``N problems, the first 20:``).

    Parameters
    ----------
    problems : list of str
        One line per problem, each already naming its location.
    """

    #: most problems listed (a list of 5000 wrong items is one head line and the first 20)
    MAX_LISTED = 20

    def __init__(self, problems: list[str], *, what: str = "system"):
        self.problems = list(problems)
        n = len(self.problems)
        if n == 1:  # one problem, one line (it names its own location)
            super().__init__(self.problems[0])
            return
        head = f"{what}: {n} problems" + (f", the first {self.MAX_LISTED}:"
                                           if n > self.MAX_LISTED else "")
        super().__init__(head + "\n" + "\n".join(f"  - {p}"
                                                  for p in self.problems[:self.MAX_LISTED]))


class AlgebraicLoopError(ConfigError):
    """Blocks with direct feedthrough form a cycle."""


class FMUError(BenchError, RuntimeError):
    """An FMU could not be read, built, loaded or stepped."""


class NonFiniteError(BenchError, ArithmeticError):
    """A block produced NaN or Inf; the run stopped."""


class SimulationError(BenchError, RuntimeError):
    """A run failed for a reason other than bad input."""


class DataError(BenchError, ValueError):
    """A data file (CSV, MCAP) is missing, corrupt or lacks the requested signal."""


class OutputError(BenchError, OSError):
    """An output file (a result, a report) could not be written: disk full, permissions."""


class HardwareError(BenchError, OSError):
    """A HIL link or device failed."""


def where(file: str | None, line: int | None = None) -> str:
    """Format a ``file:line`` location (either part may be missing)."""
    if file is None:
        return f"line {line}" if line is not None else "<input>"
    return f"{file}:{line}" if line is not None else str(file)
