"""Master: analytic results, multi-rate ZOH, delay, ordering, loops, validation, NaN, stop, clock."""

import math

import numpy as np
import pytest

from bench.blocks.delay import Delay
from bench.blocks.lti import LTI
from bench.blocks.math import Gain, Sum
from bench.blocks.python_plant import PythonPlant
from bench.blocks.sources import Ramp, Sine, Step
from bench.cosim import master as master_mod
from bench.cosim.block import Block, Port, StopSimulation, ports
from bench.cosim.master import Master, Observer
from bench.cosim.system import System
from bench.errors import AlgebraicLoopError, NonFiniteError, SimulationError, ValidationErrors


def build(blocks, connections, step=1e-3, rates=None):
    s = System(step_s=step)
    for b in blocks:
        s.add(b, rate_hz=(rates or {}).get(b.name))
    for a, b in connections:
        s.connect(a, b)
    return s


class Clock(Block):
    """Records every t it is given (output and step) and outputs t."""

    outputs = ports(("t", "s"))

    def __init__(self, name="clock", **kw):
        super().__init__(name, **kw)
        self.seen_output, self.seen_step = [], []

    def output(self, t):
        self.seen_output.append(t)
        self.y[0] = t

    def step(self, t, h):
        self.seen_step.append((t, h))


class Lag(PythonPlant):
    inputs = ports(("u", "1"))
    outputs = ports(("y", "1"))
    x0 = (0.0,)

    def f(self, t, x, u):
        return (u - x) / 0.25

    def g(self, t, x, u):
        return x


class BadAt(Block):
    """Outputs `value` from t >= at on (NaN, inf)."""

    outputs = ports(("out", "N"))

    def __init__(self, name, *, at, value):
        super().__init__(name)
        self.at, self.value = at, value

    def output(self, t):
        self.y[0] = self.value if t >= self.at - 1e-12 else 1.0

    def step(self, t, h):
        pass


class Quitter(Block):
    """Asks to stop (like an FMU's terminateSimulation) in the step starting at `at`."""

    outputs = ports(("n", "1"))

    def __init__(self, name="quit", *, at, valid=True):
        super().__init__(name)
        self.at, self.valid, self.steps = at, valid, 0

    def output(self, t):
        self.y[0] = self.steps

    def step(self, t, h):
        self.steps += 1
        if t >= self.at - 1e-12:
            raise StopSimulation("model reached its end", final_outputs_valid=self.valid)


# -- analytic results ---------------------------------------------------------------------------
def test_closed_loop_lag_matches_the_analytic_solution():
    # y' = (u - y)/0.25 with u = 2 (r - y) -> first order, gain 2/3, time constant 0.25/3
    blocks = [Step("r", time_s=0.0), Sum("e", signs="+-"), Gain("k", k=2.0), Lag("p", substeps=2)]
    s = build(blocks, [("r.y", "e.u1"), ("p.y", "e.u2"), ("e.y", "k.u"), ("k.y", "p.u")])
    r = Master(s).run(1.0)
    # sampled-data loop (u held over each step): y[k+1] = a y[k] + (1-a) * 2 (1 - y[k]), a = e^{-h/0.25}
    a = math.exp(-1e-3 / 0.25)
    y = [0.0]
    for _ in range(len(r.time) - 1):
        y.append(a * y[-1] + (1 - a) * 2.0 * (1.0 - y[-1]))
    np.testing.assert_allclose(r["p.y"], y, atol=1e-12)
    # and within the sampling error of the continuous closed loop (2/3)(1 - exp(-12 t))
    np.testing.assert_allclose(r["p.y"], 2 / 3 * (1 - np.exp(-12.0 * r.time)), atol=2e-3)


# -- multi-rate ---------------------------------------------------------------------------------
def test_multirate_blocks_update_on_their_ticks_and_hold_between():
    clock = Clock()
    slow, slower = Gain("slow", k=1.0), Gain("slower", k=1.0)
    s = build([clock, slow, slower], [("clock.t", "slow.u"), ("clock.t", "slower.u")],
              rates={"slow": 250.0, "slower": 1000.0 / 3})
    m = Master(s)
    assert (slow.period_ticks, slower.period_ticks, m.hyperperiod) == (4, 3, 12)
    r = m.run(0.05)
    k = np.arange(len(r.time))
    np.testing.assert_allclose(r["slow.y"], (k // 4) * 4 * 1e-3, atol=1e-15)
    np.testing.assert_allclose(r["slower.y"], (k // 3) * 3 * 1e-3, atol=1e-15)


def test_slow_block_steps_by_its_own_period():
    clock = Clock("c")
    s = build([clock], [], rates={"c": 100.0})
    Master(s).run(0.05)
    assert [round(t, 12) for t, _ in clock.seen_step] == [0.0, 0.01, 0.02, 0.03, 0.04]
    assert all(h == pytest.approx(0.01) for _, h in clock.seen_step)


def test_schedule_fallback_for_long_hyperperiods_gives_the_same_run(monkeypatch):
    def run():
        blocks = [Clock(), Gain("a", k=2.0), Gain("b", k=3.0)]
        s = build(blocks, [("clock.t", "a.u"), ("a.y", "b.u")], rates={"a": 1000 / 7, "b": 1000 / 11})
        return Master(s).run(0.2)

    tabulated = run()
    monkeypatch.setattr(master_mod, "_MAX_SCHEDULE", 10)
    fallback = run()
    np.testing.assert_array_equal(tabulated.signals, fallback.signals)


# -- delay --------------------------------------------------------------------------------------
def test_delay_in_a_loop_is_exact_and_breaks_the_loop():
    blocks = [Sine("r", frequency_hz=2.0), Delay("d", delay_s=0.06), Gain("g", k=1.0)]
    s = build(blocks, [("r.y", "d.u"), ("d.y", "g.u")])
    r = Master(s).run(1.0)
    np.testing.assert_array_equal(r["g.y"][60:], r["r.y"][:-60])


# -- ordering -----------------------------------------------------------------------------------
def test_gauss_seidel_order_puts_feedthrough_blocks_after_their_sources():
    # declared back to front: a Jacobi master would show one tick of lag per stage
    chain = [Gain("g3", k=2.0), Gain("g2", k=3.0), Gain("g1", k=5.0), Ramp("src", slope_per_s=1.0)]
    s = build(chain, [("src.y", "g1.u"), ("g1.y", "g2.u"), ("g2.y", "g3.u")])
    m = Master(s)
    assert [b.name for b in m.order] == ["src", "g1", "g2", "g3"]
    r = m.run(0.1)
    np.testing.assert_allclose(r["g3.y"], 30.0 * r["src.y"], atol=1e-15)
    assert r.names == ["g3.y", "g2.y", "g1.y", "src.y"]  # columns keep declaration order


def test_non_feedthrough_block_steps_with_inputs_at_t():
    class Acc(Block):
        inputs = ports(("u", "1"))
        outputs = ports(("y", "1"))

        def __init__(self, name):
            super().__init__(name)
            self.total = 0.0

        def output(self, t):
            self.y[0] = self.total

        def step(self, t, h):
            self.total += self.u[0]

    acc = Acc("acc")  # declared (and so ordered) before the ramp that drives it
    s = build([acc, Ramp("r", slope_per_s=1000.0)], [("r.y", "acc.u")])
    r = Master(s).run(0.01)
    k = np.arange(len(r.time))
    np.testing.assert_allclose(r["acc.y"], k * (k - 1) / 2, atol=1e-9)  # sum of u(0..k-1) = 0+1+..


def test_algebraic_loop_names_its_blocks():
    blocks = [Step("r"), Sum("e", signs="+-"), Gain("k", k=2.0), Gain("m", k=0.5)]
    s = build(blocks, [("r.y", "e.u1"), ("e.y", "k.u"), ("k.y", "m.u"), ("m.y", "e.u2")])
    with pytest.raises(AlgebraicLoopError) as exc:
        s.order()
    msg = str(exc.value)
    assert "algebraic loop" in msg and all(f"{n}" in msg for n in ("e", "k", "m"))
    assert "e -> k -> m -> e" in msg or "k -> m -> e -> k" in msg or "m -> e -> k -> m" in msg
    with pytest.raises(ValidationErrors, match="algebraic loop"):
        Master(s)


# -- validation: every problem at once ---------------------------------------------------------
def test_validation_reports_every_problem_at_once():
    class Motor(Block):
        inputs = (Port("cmd", "1"), Port("eff", "1", default=1.0))
        outputs = (Port("thrust", "N"),)

        def step(self, t, h):
            pass

    s = System(step_s=1e-3)
    s.add(Motor("m"), where="sys.yaml:3")
    s.add(Motor("m"), where="sys.yaml:4")                       # 1 duplicate name
    s.add(Gain("g", k=1.0), rate_hz=300.0, where="sys.yaml:5")  # 2 rate not whole ticks
    s.add(Motor("m2"), where="sys.yaml:6")
    s.add(Delay("d", delay_s=0.0015), where="sys.yaml:7")       # 3 delay off the grid
    s.connect("g.y", "m.cmmd", where="sys.yaml:9")             # 4 unknown port (nearest 'cmd')
    s.connect("nope.y", "g.u", where="sys.yaml:10")            # 5 unknown block
    s.connect("m.thrust", "m2.cmd", where="sys.yaml:11")       # 6 unit mismatch N -> 1
    s.connect("m.thrust", "m2.cmd", where="sys.yaml:12")       # 7 driven twice
    # 8, 9: m.cmd and d.u not connected (m2.eff has a default: fine)
    with pytest.raises(ValidationErrors) as exc:
        Master(s)
    probs = exc.value.problems
    text = "\n".join(probs)
    assert "sys.yaml:4: duplicate block name 'm'" in text
    assert "sys.yaml:5: block 'g': rate 300 Hz is not a whole number" in text
    assert "sys.yaml:7: block 'd': delay_s = 0.0015 s" in text
    assert "sys.yaml:9:" in text and "no input 'cmmd' (did you mean 'cmd'?)" in text
    assert "sys.yaml:10:" in text and "unknown block 'nope'" in text
    assert "sys.yaml:11:" in text and "unit mismatch" in text
    assert "sys.yaml:12:" in text and "driven twice" in text
    assert "input m.cmd [1] is not connected" in text and "input d.u [*] is not connected" in text
    assert "m2.eff" not in text and "g.u" not in text.replace("nope.y -> g.u", "")
    assert len(probs) == 10  # the unit mismatch is reported for both of the duplicate wires


# -- non-finite values and termination ---------------------------------------------------------
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_output_stops_naming_time_block_and_port(value):
    s = build([Step("ok"), BadAt("motor", at=0.25, value=value)], [])
    with pytest.raises(NonFiniteError) as exc:
        Master(s).run(1.0)
    msg = str(exc.value)
    assert "t = 0.25 s" in msg and "motor.out [N]" in msg


def test_non_finite_stop_still_finishes_observers_and_terminates_blocks():
    class Rec(Observer):
        finished = "no"

        def finish(self, result):
            Rec.finished = result

    class Term(BadAt):
        terminated = False

        def terminate(self):
            Term.terminated = True

    s = build([Term("b", at=0.0, value=math.nan)], [])
    with pytest.raises(NonFiniteError):
        Master(s).run(0.1, observers=[Rec()])
    assert Rec.finished is None and Term.terminated


def test_stop_simulation_ends_cleanly_with_consistent_final_outputs():
    q = Quitter(at=0.3)
    blocks = [Step("u", time_s=0.0), q, LTI("lag", num=[1.0], den=[0.25, 1.0])]
    r = Master(build(blocks, [("u.y", "lag.u")])).run(1.0)
    assert r.stopped_by == "quit" and r.stop_reason == "model reached its end"
    assert r.stop_time == pytest.approx(0.301) and r.time[-1] == pytest.approx(0.301)
    # the lag (after the quitter in order) still stepped to the stop time
    assert r["lag.y"][-1] == pytest.approx(1.0 - math.exp(-0.301 / 0.25), abs=1e-12)
    assert r["quit.n"][-1] == 301


def test_stop_simulation_without_valid_outputs_ends_at_the_last_good_tick():
    r = Master(build([Quitter(at=0.3, valid=False)], [])).run(1.0)
    assert r.stopped_by == "quit" and r.time[-1] == pytest.approx(0.3) and r.ticks == 300


# -- the clock ----------------------------------------------------------------------------------
def test_time_is_k_times_h_without_drift():
    h, n = 0.1, 10_000
    clock = Clock()
    r = Master(build([clock], [], step=h)).run(n * h)
    k = np.arange(n + 1)
    assert clock.seen_output[1:] == [kk * h for kk in range(n + 1)]  # [0] is the t0 refresh
    np.testing.assert_array_equal(r["clock.t"], k * h)
    assert r.time[-1] == n * h == 1000.0
    acc = 0.0
    for _ in range(n):
        acc += h
    assert acc != n * h  # what accumulating would have given: the bug this guards against


def test_stop_time_off_the_grid_is_an_error():
    m = Master(build([Clock()], []))
    with pytest.raises(SimulationError, match="not a whole number"):
        m.run(0.0105)
    with pytest.raises(SimulationError, match="before the start"):
        m.run(0.1, start_time=0.2)


def test_start_time_observers_and_pacer():
    calls = []

    class Rec(Observer):
        def start(self, master):
            calls.append("start")

        def tick(self, k, t, Y):
            calls.append((k, round(t, 12), float(Y[0])))

        def finish(self, result):
            calls.append(("finish", result.ticks))

    paced = []
    m = Master(build([Clock()], []))
    r = m.run(0.503, start_time=0.5, observers=[Rec()], pacer=lambda k, t: paced.append(k))
    assert calls[0] == "start" and calls[-1] == ("finish", 3)
    assert calls[1:-1] == [(500, 0.5, 0.5), (501, 0.501, 0.501), (502, 0.502, 0.502), (503, 0.503, 0.503)]
    assert paced == [500, 501, 502, 503]
    assert r.time.tolist() == pytest.approx([0.5, 0.501, 0.502, 0.503])
    assert Master(build([Clock()], [])).run(0.01, history=False).time.size == 0


def test_result_lookup_names_the_signals():
    r = Master(build([Clock()], [])).run(0.01)
    with pytest.raises(KeyError, match="clock.t"):
        r["clock.x"]


@pytest.mark.parametrize("where", ["output", "step"])
def test_a_bug_in_a_block_is_one_line_naming_block_time_and_phase(where):
    class Buggy(Block):
        outputs = ports("y")

        def output(self, t):
            if where == "output" and t >= 0.0021:
                raise ZeroDivisionError("division by zero")

        def step(self, t, h):
            if where == "step" and t >= 0.0021:
                {}["missing"]

    with pytest.raises(SimulationError) as exc:
        Master(build([Step("s"), Buggy("bug")], [])).run(1.0)
    msg = str(exc.value)
    expected = {"output": "t = 0.003 s: block 'bug' output failed: ZeroDivisionError",
                "step": "t = 0.003 s: block 'bug' step failed: KeyError"}[where]
    assert msg.startswith(expected), msg
    assert isinstance(exc.value.__cause__, (ZeroDivisionError, KeyError))


def test_stop_simulation_from_an_output_ends_with_the_last_whole_tick():
    class Link(Block):
        outputs = ports("imu")

        def output(self, t):
            if t >= 0.0049:
                raise StopSimulation("IMU stale")
            self.y[0] = t

        def step(self, t, h):
            pass

    r = Master(build([Clock(), Link("link")], [])).run(1.0)
    assert r.stopped_by == "link" and r.stop_reason == "IMU stale"
    assert r.ticks == 4 and r.time[-1] == pytest.approx(0.004) and r["link.imu"][-1] == 0.004
