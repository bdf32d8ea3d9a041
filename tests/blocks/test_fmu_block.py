"""FMU block on the master: the bench's own C FMUs (fmus/lag, feedthrough, stop_at, nan_after),
FMI 2 and FMI 3 from one source, with and without the C accelerator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bench.blocks.fmu import FMUBlock
from bench.blocks.fmu_build import ensure_fmu
from bench.cosim.block import Block, ports
from bench.cosim.master import Master
from bench.cosim.system import System
from bench.errors import AlgebraicLoopError, ConfigError, FMUError, NonFiniteError, ValidationErrors

FMUS = Path(__file__).resolve().parents[2] / "fmus"
SUFFIX = {2: ".fmu", 3: ".fmi3.fmu"}


@pytest.fixture(scope="session")
def fmu():
    """fmu(name, version) -> path of fmus/<name>.fmu / .fmi3.fmu, built when stale."""
    def get(name, version):
        return ensure_fmu(FMUS / f"{name}{SUFFIX[version]}")
    return get


@pytest.fixture(params=[True, False], ids=["stepper", "ctypes"])
def accel(request, monkeypatch):
    """Run each test with the C accelerator and with the pure-ctypes path."""
    monkeypatch.setattr(FMUBlock, "use_stepper", request.param)
    return request.param


class Signal(Block):
    """u(t) = a for t < t_switch, b after: drives the FMUs through the master."""

    outputs = ports(("u", "*"))

    def __init__(self, name, a, b, t_switch, unit="*"):
        self.outputs = ports(("u", unit))
        super().__init__(name)
        self.a, self.b, self.t_switch = a, b, t_switch

    def output(self, t):
        self.y[0] = self.a if t < self.t_switch - 1e-12 else self.b

    def step(self, t, h):
        pass


class Gain(Block):
    """Feedthrough y = k u (for loop detection)."""

    inputs = ports(("u", "rad"))
    outputs = ports(("y", "rad"))
    feedthrough = True

    def output(self, t):
        self.y[0] = 0.5 * self.u[0]

    def step(self, t, h):
        pass


def lag_exact(t, K, T, y0, u):
    return K * u + (y0 - K * u) * np.exp(-t / T)


@pytest.mark.parametrize("version", [2, 3])
def test_lag_matches_exp_solution(fmu, accel, version):
    block = FMUBlock("lag", fmu("lag", version), start={"u": 0.7, "K": 2.0, "T": 0.05, "y0": -0.3})
    assert [p.name for p in block.inputs] == ["u"] and [p.name for p in block.outputs] == ["y"]
    assert block.feedthrough is False
    r = Master(System(step_s=1e-3).add(block)).run(0.4)
    exact = lag_exact(r.time, 2.0, 0.05, -0.3, 0.7)
    # RK4 at 1 ms on T = 50 ms: local error ~ (h/T)^5 / 120 per step
    assert np.max(np.abs(r["lag.y"] - exact)) < 1e-9
    assert r.time[-1] == pytest.approx(0.4) and r.ticks == 400


@pytest.mark.parametrize("version", [2, 3])
def test_lag_driven_by_a_block_switching_input(fmu, accel, version):
    block = FMUBlock("lag", fmu("lag", version), start={"T": 0.1})
    system = System(step_s=1e-3).add(Signal("src", 1.0, -1.0, 0.25, unit="1")).add(block)
    system.connect("src.u", "lag.u")
    r = Master(system).run(0.6)
    t = r.time
    y_switch = lag_exact(0.25, 1.0, 0.1, 0.0, 1.0)
    exact = np.where(t <= 0.25, lag_exact(t, 1.0, 0.1, 0.0, 1.0),
                     lag_exact(t - 0.25, 1.0, 0.1, y_switch, -1.0))
    assert np.max(np.abs(r["lag.y"] - exact)) < 1e-9


@pytest.mark.parametrize("version", [2, 3])
def test_substeps_and_multirate(fmu, accel, version):
    # 10 ms block period on a 1 ms master, 5 doSteps of 2 ms each.  Zero-order hold: the step at
    # tick 10j computes the output at 10(j+1), which becomes visible at tick 10(j+1), when the
    # block is next due; ticks 10j .. 10j+9 show the value at 10j
    block = FMUBlock("lag", fmu("lag", version), start={"u": 1.0, "T": 0.1}, substeps=5,
                     period_ticks=10)
    r = Master(System(step_s=1e-3).add(block)).run(0.2)
    held_t = np.floor(r.time / 0.01 + 1e-9) * 0.01
    assert np.max(np.abs(r["lag.y"] - lag_exact(held_t, 1.0, 0.1, 0.0, 1.0))) < 1e-9
    assert r["lag.y"][0] == r["lag.y"][9] != r["lag.y"][10]  # held over the whole period
    assert r["lag.y"][10] == pytest.approx(lag_exact(0.01, 1.0, 0.1, 0.0, 1.0), abs=1e-9)


@pytest.mark.parametrize("version", [2, 3])
def test_feedthrough_output_same_tick_and_ports(fmu, accel, version):
    block = FMUBlock("ft", fmu("feedthrough", version), start={"gain": 3.0, "offset": 0.5})
    assert block.feedthrough is True
    assert [(p.name, p.unit) for p in block.outputs] == [("y", "rad"), ("integral", "rad.s")]
    assert [(p.name, p.unit) for p in block.inputs] == [("u", "rad")]
    system = System(step_s=0.01).add(Signal("src", 1.0, 2.0, 0.5, unit="rad")).add(block)
    system.connect("src.u", "ft.u")
    r = Master(system).run(1.0)
    u = np.where(r.time < 0.5 - 1e-12, 1.0, 2.0)
    np.testing.assert_allclose(r["ft.y"], 3.0 * u + 0.5, rtol=0, atol=1e-12)  # no one-step lag
    # integral of the held input: 1*t up to 0.5, then 0.5 + 2*(t-0.5)
    np.testing.assert_allclose(r["ft.integral"], np.where(r.time <= 0.5, r.time, 0.5 + 2 * (r.time - 0.5)),
                               atol=1e-12)


@pytest.mark.parametrize("version", [2, 3])
def test_feedthrough_flag_follows_chosen_ports(fmu, version):
    assert FMUBlock("a", fmu("feedthrough", version), outputs=["integral"]).feedthrough is False
    assert FMUBlock("b", fmu("feedthrough", version), inputs=[]).feedthrough is False
    assert FMUBlock("c", fmu("stop_at", version)).feedthrough is True


def test_feedthrough_fmu_in_a_loop_is_an_algebraic_loop(fmu):
    system = System(step_s=0.01).add(FMUBlock("ft", fmu("feedthrough", 2), outputs=["y"])).add(Gain("g"))
    system.connect("ft.y", "g.u").connect("g.y", "ft.u")
    with pytest.raises((AlgebraicLoopError, ValidationErrors), match="ft"):
        Master(system)


@pytest.mark.parametrize("version", [2, 3])
def test_state_get_set_round_trip(fmu, accel, version):
    block = FMUBlock("lag", fmu("lag", version), start={"u": 1.0, "T": 0.1})
    h = 1e-3
    block.initialize(0.0)
    try:
        for k in range(100):
            block.step(k * h, h)
        snap = block.get_state()
        assert snap is not None
        first = []
        for k in range(100, 200):
            block.step(k * h, h)
            first.append(block.y[0])
        block.set_state(snap)
        assert block.y[0] == pytest.approx(lag_exact(0.1, 1, 0.1, 0, 1), abs=1e-9)
        again = []
        for k in range(100, 200):
            block.step(k * h, h)
            again.append(block.y[0])
        assert again == first  # bit-identical replay from the checkpoint
        assert first[-1] == pytest.approx(lag_exact(0.2, 1, 0.1, 0, 1), abs=1e-9)
    finally:
        block.terminate()


@pytest.mark.parametrize("version", [2, 3])
def test_fmu_termination_ends_run_cleanly(fmu, accel, version):
    block = FMUBlock("stopper", fmu("stop_at", version), start={"stop_time": 0.25, "u": 1.0})
    r = Master(System(step_s=0.01).add(block)).run(1.0)
    assert r.stopped_by == "stopper"
    assert "terminat" in r.stop_reason
    assert r.stop_time == pytest.approx(0.25)
    assert r.time[-1] == pytest.approx(0.25) and len(r.time) == 26
    np.testing.assert_allclose(r["stopper.y"], r.time + 1.0, atol=1e-12)  # last row valid


@pytest.mark.parametrize("version", [2, 3])
def test_termination_inside_substeps(fmu, accel, version):
    # stop_time 0.33 falls inside the 4th 0.1 s period (sub-steps of 0.01 s): the run ends there
    block = FMUBlock("stopper", fmu("stop_at", version), start={"stop_time": 0.33}, substeps=10)
    r = Master(System(step_s=0.1).add(block)).run(1.0)
    assert r.stopped_by == "stopper"
    assert r.stop_time == pytest.approx(0.3)  # outputs at 0.4 are not valid: last row 0.3
    assert r.time[-1] == pytest.approx(0.3)


@pytest.mark.parametrize("version", [2, 3])
def test_nan_output_stops_with_block_port_and_time(fmu, accel, version):
    block = FMUBlock("nan", fmu("nan_after", version), start={"t_nan": 0.25})
    with pytest.raises(NonFiniteError, match=r"t = 0\.26 s in nan\.y"):
        Master(System(step_s=0.01).add(block)).run(1.0)


def test_two_instances_are_independent(fmu, accel):
    a = FMUBlock("a", fmu("lag", 2), start={"u": 1.0, "T": 0.1})
    b = FMUBlock("b", fmu("lag", 2), start={"u": -2.0, "T": 0.2})
    r = Master(System(step_s=1e-3).add(a).add(b)).run(0.3)
    assert np.max(np.abs(r["a.y"] - lag_exact(r.time, 1, 0.1, 0, 1))) < 1e-9
    assert np.max(np.abs(r["b.y"] - lag_exact(r.time, 1, 0.2, 0, -2))) < 1e-9


def test_rerun_reinstantiates(fmu):
    block = FMUBlock("lag", fmu("lag", 3), start={"u": 1.0})
    master = Master(System(step_s=1e-3).add(block))
    first = master.run(0.1)["lag.y"].copy()
    np.testing.assert_array_equal(master.run(0.1)["lag.y"], first)


def test_unknown_variable_names_nearest(fmu):
    with pytest.raises(ConfigError, match=r"input 'uu' does not exist \(did you mean 'u'\?\)"):
        FMUBlock("lag", fmu("lag", 2), inputs=["uu"])
    with pytest.raises(ConfigError, match=r"output 'Y' does not exist.*did you mean 'y'"):
        FMUBlock("lag", fmu("lag", 3), outputs=["Y"])
    with pytest.raises(ConfigError, match=r"unknown variable 'tau'"):
        FMUBlock("lag", fmu("lag", 2), start={"tau": 1.0})
    with pytest.raises(ConfigError, match=r"'y' .*cannot be given a start value"):
        FMUBlock("lag", fmu("lag", 2), start={"y": 1.0})
    with pytest.raises(ConfigError, match=r"'K' is a parameter variable, not an input"):
        FMUBlock("lag", fmu("lag", 2), inputs=["K"])


@pytest.mark.parametrize("version", [2, 3])
def test_invalid_parameter_fails_initialisation_with_the_fmu_message(fmu, version):
    block = FMUBlock("lag", fmu("lag", version), start={"T": 0.0})
    with pytest.raises(FMUError, match="T must be > 0"):
        Master(System(step_s=1e-3).add(block)).run(0.01)
