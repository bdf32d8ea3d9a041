"""Excitation signals of Table 2 for a motor test stand.

Usage: ``write_excitation(excitation("chirp", mean=0.5, amplitude=0.05), "chirp.csv")``
(``bench excite chirp``: 60 s at 1 kHz, 0-10 Hz).

* ``chirp``: M_cmd = mean + A sin(2π φ(t)), a linear sweep f0 → f1 over the duration
  (``scipy.signal.chirp``), starting at the mean. Table 2: means 0.48, 0.5, 0.52, 0.54; amplitudes
  0.05 and 0.1; 0-10 Hz; 60 s.
* ``square-chirp``: the same sweep through a sign, mean ± A. Table 2 validation: mean 0.49,
  amplitude 0.0725, 0-10 Hz, 60 s.

Each record carries ``m_cmd`` (the modified command, thrust ∝ M_cmd, eq. 8) and ``m_star_cmd``
= √M_cmd, what the ESC is sent (eq. 7; docs/design.md). The default rate, 1 kHz, is the paper's
load-cell rate (Sec. 3.1.3).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from bench.errors import ConfigError, DataError

if TYPE_CHECKING:  # numpy is imported where the arrays are made (fast --help)
    import numpy as np

#: Table 2 defaults per kind: (mean, amplitude)
TABLE2 = {"chirp": (0.5, 0.1), "square-chirp": (0.49, 0.0725)}


@dataclass(frozen=True)
class Excitation:
    """A sampled excitation: time [s] and M_cmd, both shape (n,)."""

    kind: str
    time: np.ndarray
    m_cmd: np.ndarray

    @property
    def m_star_cmd(self) -> np.ndarray:
        """ESC command √M_cmd (eq. 7)."""
        return self.m_cmd ** 0.5


def excitation(kind: str, *, mean: float | None = None, amplitude: float | None = None,
               f0: float = 0.0, f1: float = 10.0, duration: float = 60.0,
               rate: float = 1000.0) -> Excitation:
    """Sample a Table 2 excitation.

    Parameters
    ----------
    kind : {"chirp", "square-chirp"}
    mean, amplitude : float, optional
        M_cmd mean and amplitude [1] (default: Table 2's first row for ``kind``).
    f0, f1 : float
        Start and end frequency [Hz].
    duration : float
        Length [s].
    rate : float
        Sample rate [Hz].

    Raises
    ------
    ConfigError
        Unknown kind, non-positive duration/rate, f1 at or above Nyquist, or a command leaving [0, 1].
    """
    import numpy as np
    from scipy.signal import chirp

    if kind not in TABLE2:
        raise ConfigError(f"excitation: expected one of {', '.join(TABLE2)}, got {kind!r}")
    m0, a0 = TABLE2[kind]
    mean = m0 if mean is None else float(mean)
    amplitude = a0 if amplitude is None else float(amplitude)
    if not duration > 0 or not rate > 0:
        raise ConfigError(f"excitation: expected duration > 0 s and rate > 0 Hz, got "
                          f"{duration!r} s and {rate!r} Hz")
    if not (0 <= f0 and 0 <= f1 and max(f0, f1) < rate / 2):
        raise ConfigError(f"excitation: expected 0 <= f0, f1 < rate/2 = {rate / 2:g} Hz, "
                          f"got f0 = {f0!r}, f1 = {f1!r}")
    if amplitude < 0 or mean - amplitude < 0 or mean + amplitude > 1:
        raise ConfigError(f"excitation: expected 0 <= mean ± amplitude <= 1 (M_cmd is clamped to "
                          f"[0, 1]), got mean {mean!r}, amplitude {amplitude!r}")
    n = int(round(duration * rate)) + 1
    t = np.arange(n) / rate  # t = k/rate, never accumulated
    s = chirp(t, f0=f0, t1=duration, f1=f1, method="linear", phi=-90)  # sine: starts at the mean
    if kind == "square-chirp":
        s = np.where(s >= 0, 1.0, -1.0)
    return Excitation(kind, t, mean + amplitude * s)


def write_excitation(exc: Excitation, path: str | Path) -> Path:
    """Write ``exc`` as CSV (``time,m_cmd,m_star_cmd``) or bench MCAP (topic ``/excite/command``).

    Raises
    ------
    DataError
        Unknown extension or an unwritable path.
    """
    import numpy as np

    p = Path(path)
    suffix = p.suffix.lower()
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        if suffix == ".csv":
            data = np.column_stack([exc.time, exc.m_cmd, exc.m_star_cmd])
            np.savetxt(p, data, delimiter=",", header="time,m_cmd,m_star_cmd", comments="",
                       fmt="%.9g")
        elif suffix == ".mcap":
            from bench.recording.recorder import Recorder

            with Recorder(p, metadata={"excitation": exc.kind}) as rec:
                for k, (tk, m) in enumerate(zip(exc.time, exc.m_cmd)):
                    rec.write(TOPIC, int(round(tk * 1e9)), {"m_cmd": float(m),
                                                            "m_star_cmd": float(np.sqrt(m))}, tick=k)
        else:
            raise DataError(f"{p}: expected a .csv or .mcap output file, got {suffix or 'no extension'!r}")
    except OSError as exc_:
        raise DataError(f"{p}: cannot write: {exc_.strerror or exc_}") from None
    return p


#: MCAP topic of an excitation record (fields m_cmd, m_star_cmd)
TOPIC = "/excite/command"
