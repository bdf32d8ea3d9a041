"""A minimal roll loop around a bridge, for rig checks, tests and the timing benchmark.

Usage: ``system = pd_roll_system(bridge, rate_hz=1000)`` (a 10 deg roll step at 1 s).

``bench hil CASE.yaml`` flies the case's own controller; this PD loop (ours, not from the paper)
exists so the HIL machinery (links, protocols, real-time loop, watchdog) can be exercised at any
loop rate without the case and controller stack:

    tau_x_cmd = kp (ref - phi) - kd p,   f_t_cmd = hover (eq. 13)

With kp = 0.25, kd = 0.06 on the paper's roll rig (2687 / (s^2 (s + 15.36)), eq. 28) *without*
the vehicle's 60 ms command delay (emulated ``command_delay_s: 0``) it settles a 10 deg step in
about a second; with the delay it oscillates (the case's LQG predicts across the delay).
"""

from __future__ import annotations

import math


def pd_roll_system(bridge, *, rate_hz: float, step_deg: float = 10.0, step_time_s: float = 1.0,
                   kp: float = 0.25, kd: float = 0.06, hover: float | None = None):
    """A :class:`~bench.cosim.system.System` at ``1 / rate_hz`` with ``bridge`` as ``plant``.
    """
    from bench.cosim.registry import make_block
    from bench.cosim.system import System
    from bench.vehicle import load_vehicle

    hover = load_vehicle(None).hover_command if hover is None else hover
    s = System(step_s=1.0 / rate_hz)
    s.add(bridge)
    s.add(make_block("step", "ref", {"time_s": step_time_s, "final": math.radians(step_deg)}))
    s.add(make_block("constant", "hover", {"value": hover}))
    s.add(make_block("sum", "err", {"signs": "+-"}))
    s.add(make_block("gain", "kp", {"k": kp}))
    s.add(make_block("gain", "kd", {"k": kd}))
    s.add(make_block("sum", "tau", {"signs": "+-"}))
    for src, dst in (("ref.y", "err.u1"), ("plant.phi", "err.u2"), ("err.y", "kp.u"), ("plant.p", "kd.u"),
                     ("kp.y", "tau.u1"), ("kd.y", "tau.u2"), ("tau.y", "plant.tau_x_cmd"),
                     ("hover.y", "plant.f_t_cmd")):
        s.connect(src, dst)
    return s
