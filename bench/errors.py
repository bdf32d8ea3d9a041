"""One error tree for the whole bench.

Every message says *what* went wrong, *where* (``file:line``, ``block.port`` or a field path),
what was *expected* and what was *got*.  The CLI turns any :class:`BenchError` into one line on
stderr and exit code 2; a traceback reaching a user is a bug.

Each subclass also inherits the matching builtin so callers can keep catching ``ValueError`` etc.
"""

from __future__ import annotations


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
