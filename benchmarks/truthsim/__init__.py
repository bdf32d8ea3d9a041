"""Truth simulator: synthetic "real" flight records with hidden physics, for proving the diagnosis.

Deliberately independent of :mod:`bench.diagnose` (it must not import it): its own integration
(1 kHz exact ZOH of the continuous roll axis, effects at 1 kHz, controller at 200 Hz), so the
diagnosis is tested against a different discretisation than its own.
"""

from benchmarks.truthsim.axis import TruthSpec, simulate, simulate_signals, write_csv  # noqa: F401
