"""The bench's one FMI layer: every FMU the bench opens, loads or steps goes through here.

Usage::

    from bench.fmi import instantiate, open_fmu
    archive = open_fmu("fmus/lag.fmu")         # bounded, contained extraction
    fmu = instantiate(archive, "lag")          # Fmi2Instance or Fmi3Instance, same methods

- :mod:`bench.fmi.archive`: bounded, contained extraction; model description; output
  dependencies (``open_fmu``, ``Limits``, ``describe_fmu``);
- :mod:`bench.fmi.instance`: ``Fmi2Instance`` / ``Fmi3Instance``, the same methods for both
  versions, one status check raising :class:`~bench.fmi.instance.FMICallError` with the FMU's
  log lines (``instantiate``, ``apply_start``);
- :mod:`bench.fmi.fast`: prebuilt calls for a block's ports and the C stepper (``PortCalls``);
- :mod:`bench.fmi.scratch`: extraction folders that a killed run cannot leave behind.

No other module loads an FMU's library or uses fmpy's FMU classes.
"""

from bench.fmi.archive import FMUArchive, Limits, describe_fmu, open_fmu, safe_extract, unit_of
from bench.fmi.instance import (
                                Fmi2Instance,
                                Fmi3Instance,
                                FMICallError,
                                Instance,
                                StepOutcome,
                                apply_start,
                                convert,
                                instantiate,
)

__all__ = ["FMUArchive", "Limits", "describe_fmu", "open_fmu", "safe_extract", "unit_of",
           "FMICallError", "Fmi2Instance", "Fmi3Instance", "Instance", "StepOutcome",
           "apply_start", "convert", "instantiate"]
