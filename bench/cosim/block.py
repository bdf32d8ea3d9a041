"""The Block contract: the one abstraction every simulated or real component implements.

Usage::

    class Doubler(Block):
        inputs = ports(("u", "*"))
        outputs = ports(("y", "*"))
        feedthrough = True                   # y at t depends on u at t
        stateless = True                     # nothing to step

        def output(self, t):
            self.y[0] = 2.0 * self.u[0]

        def step(self, t, h):
            pass

Semantics of one master tick ``k`` at ``t = k*h`` (see :mod:`bench.cosim.master`):

1. *output pass*, in Gauss-Seidel order: for each block due at ``k``, the master copies the
   block's inputs into ``block.u`` and calls :meth:`Block.output` (``t``).  After it, ``block.y``
   holds the outputs at ``t``.  Blocks without direct feedthrough usually need do nothing here:
   their outputs at ``t`` were produced by the previous :meth:`Block.step`.
2. observers (recorder, in-memory history) see every output at ``t``;
3. *step pass*: each due block's :meth:`Block.step` (``t, h_block``) advances its state to
   ``t + h_block`` with its inputs at ``t`` held (zero-order hold), where
   ``h_block = period_ticks * h``.  Between updates a block's outputs are held.  Blocks with
   :attr:`stateless` set are not stepped.

Must implement: :attr:`inputs`, :attr:`outputs` (tuples of :class:`Port`), :meth:`step`.
May implement: :meth:`bind`, :meth:`initialize`, :meth:`output`, :meth:`terminate`,
:meth:`get_state`, :meth:`set_state`, and set :attr:`feedthrough`.

Before anything runs, :meth:`bench.cosim.system.System.validate` calls :meth:`Block.bind` with the
block's period in seconds, so blocks whose behaviour depends on it (a continuous LTI discretised at
its period, a delay that must be a whole number of periods) can prepare and report problems; it
may also settle :attr:`feedthrough` (a zero delay is feedthrough, a positive one is not).

``u`` and ``y`` are float64 arrays owned by the master once the system is built (``y`` is a
view into the master's signal buffer, or, for a block without feedthrough and ``period_ticks``
> 1, a private array the master publishes when the block is next due): write ``y`` in place
(``self.y[0] = ...``), never rebind either during a run, never write ``u``, and allocate nothing
per step.  ``bind`` may still
replace ``u`` (the master reads ``block.u`` after validation).  A block that sets
:attr:`input_views` lets the master make ``u`` a view into the signal buffer.  Unconnected
inputs hold their port default from the first output pass on (they are not copied every tick).
A block with nothing to refresh at ``t`` leaves :meth:`output` as the base no-op; the master then
skips the call.

Decisions
---------
The contract follows FMI co-simulation (``doStep`` advances from t to t+h with inputs held), so an
FMU and a Python block are stepped alike, and python-can's ``BusABC`` (a base class with a few
hooks a subclass must or may implement, and working defaults for the rest), so the master calls
every hook unconditionally instead of probing blocks.  Hooks that a subclass overrides keep the
docstrings here; an override documents only what it adds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Port:
    """A named scalar signal with a unit.

    Parameters
    ----------
    name : str
        Port name, unique among the block's inputs (or outputs).
    unit : str
        SI unit string (``"rad"``, ``"rad/s"``, ``"N"``, ``"1"`` for normalised commands).
        ``"*"`` means the block is unit-agnostic on this port (a gain, a delay): no unit check.
    description : str
        One line for ``--help`` style listings.
    """

    name: str
    unit: str = "1"
    description: str = ""
    #: value an *input* takes when left unconnected (``None``: it must be connected).  For optional
    #: inputs such as disturbance forces (0) or motor efficiency (1).
    default: float | None = None


def ports(*specs: str | tuple[str, str] | Port) -> tuple[Port, ...]:
    """Build a port tuple from ``"name"``, ``("name", "unit")`` or :class:`Port` items."""
    out = []
    for s in specs:
        if isinstance(s, Port):
            out.append(s)
        elif isinstance(s, str):
            out.append(Port(s))
        else:
            out.append(Port(*s))
    return tuple(out)


class StopSimulation(Exception):
    """Raised by a block from :meth:`Block.step` (or :meth:`Block.output`) to end the run cleanly.

    From ``output`` the tick in progress is dropped and the run ends with the last whole tick.

    The FMU block raises it when an FMU returns ``terminateSimulation`` (FMI 3) or
    ``fmi2Discard`` with ``fmi2Terminated`` (FMI 2).  The master records the time, the block
    and ``reason``, keeps the outputs up to that point and returns normally.
    """

    def __init__(self, reason: str, *, final_outputs_valid: bool = True):
        super().__init__(reason)
        self.reason = reason
        #: whether ``y`` after the failed step is valid at t + h (FMI: outputs at the stop time)
        self.final_outputs_valid = final_outputs_valid


class Block:
    """Base class of every block.

    Parameters
    ----------
    name : str
        Instance name, unique in a system (used in ``block.port`` addresses and MCAP topics).
    period_ticks : int, optional
        Update period in master ticks (1 = every base step).  A 100 Hz controller on a 1 kHz master
        has 10.  Set by the system from ``rate_hz`` when given.
    """

    #: input ports; subclasses set these (class attribute or in ``__init__``)
    inputs: tuple[Port, ...] = ()
    #: output ports
    outputs: tuple[Port, ...] = ()
    #: True when an output at ``t`` depends on the input at ``t`` (D != 0).  The master orders
    #: feedthrough blocks after their sources, and a cycle of feedthrough blocks is an algebraic loop.
    feedthrough: bool = False
    #: True when the block only *reads* ``u`` (in output/step) and keeps no other reference to
    #: that array: the master may then make ``u`` a view into its signal buffer (no copy per tick)
    input_views: bool = False
    #: True when :meth:`step` does nothing (static maps such as a gain): the master skips it
    stateless: bool = False
    #: MCAP topic grouping of the outputs: topic suffix -> output port names, recorded on
    #: ``/<name>/<suffix>``; outputs in no group go on ``/<name>`` (docs/design.md: one topic per port group)
    output_groups: dict[str, tuple[str, ...]] = {}

    #: the block's own period [s] (``period_ticks * step_s``), set by :meth:`bind`
    period_s: float | None = None

    def __init__(self, name: str, *, period_ticks: int = 1):
        self.name = name
        self.period_ticks = int(period_ticks)
        self.u = np.zeros(len(self.inputs))
        self.y = np.zeros(len(self.outputs))

    # -- hooks -------------------------------------------------------------------------------
    def bind(self, period_s: float) -> list[str]:
        """Learn the block's period [s] before the run; return problems (one line each).

        Called by :meth:`~bench.cosim.system.System.validate` before ordering.  Overrides call
        ``super().bind(period_s)`` first.  Problems are returned, not raised, so that the whole
        system is reported at once.
        """
        self.period_s = period_s
        return []

    def initialize(self, t0: float) -> None:
        """Prepare to run from ``t0`` [s]; ``y`` must hold valid outputs at ``t0`` afterwards
        (for feedthrough blocks, :meth:`output` is called right after with the inputs set)."""

    def output(self, t: float) -> None:
        """Refresh ``y`` at time ``t`` [s] from the state and the inputs in ``u``.

        Must not change the state: the master may call it more than once for the same ``t``
        (at ``t0`` before observers start, and again in the first tick).
        """

    def step(self, t: float, h: float) -> None:
        """Advance the state from ``t`` to ``t + h`` [s] with ``u`` held constant."""
        raise NotImplementedError(f"{type(self).__name__}.step")

    def terminate(self) -> None:
        """Release resources; called once, also after errors."""

    def get_state(self):
        """Return an opaque snapshot of the state (checkpoints); ``None`` if unsupported."""
        return None

    def set_state(self, state) -> None:
        """Restore a snapshot from :meth:`get_state`."""
        raise NotImplementedError(f"{type(self).__name__} cannot restore its state")

    # -- helpers -----------------------------------------------------------------------------
    def input_index(self, port: str) -> int:
        """Index of input ``port`` in ``u`` (KeyError if absent)."""
        for i, p in enumerate(self.inputs):
            if p.name == port:
                return i
        raise KeyError(port)

    def output_index(self, port: str) -> int:
        """Index of output ``port`` in ``y`` (KeyError if absent)."""
        for i, p in enumerate(self.outputs):
            if p.name == port:
                return i
        raise KeyError(port)

    def describe(self) -> dict:
        """Ports, units and rate as a plain dict (for ``--json`` listings and MCAP metadata)."""
        return {
            "name": self.name,
            "kind": type(self).__name__,
            "period_ticks": self.period_ticks,
            "feedthrough": self.feedthrough,
            "inputs": [{"name": p.name, "unit": p.unit} for p in self.inputs],
            "outputs": [{"name": p.name, "unit": p.unit} for p in self.outputs],
        }

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}>"
