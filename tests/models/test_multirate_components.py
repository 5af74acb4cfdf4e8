"""Multi-rate controllers built from sampled components (mbd.models.rate_groups).

References: the schedules are computed by hand from the periods and offsets (a group is
due at base tick ``k`` when ``k mod every == offset``), and the rate transitions follow
the synchronous semantics written down in the module (Modelica Language Specification
3.6, chapter 16: a slower group reads a faster one at its own tick, ``subSample``; a
faster group reads the slower one's output held, from the base tick after the slower
tick, ``previous(superSample(...))``).  Each sampler outputs the ramp input ``r(t) = t``
it sampled, so a value names the tick it was taken at.
"""

import math

import numpy as np
import pytest

from mbd.models import Component, DeclarationError, MultirateError, flatten
from mbd.models.connectors import RealInput, RealOutput
from mbd.models.library.blocks import DiscretePI, FirstOrder
from mbd.simulation import simulate
from mbd.system import System

BASE = 1e-3


class Sampler(Component):
    """``y = u`` at every sample; with ``count`` also a state counting the samples."""

    def __init__(self, every: int, offset: int = 0, group: str | None = None, **kw):
        self.cfg = (every * BASE, offset * BASE, group)
        super().__init__(**kw)

    def build(self):
        Ts, offset, group = self.cfg
        self.sample(Ts, offset=offset, group=group)
        self.u = RealInput("s", start=-1.0)
        self.y = RealOutput("s", start=-1.0)
        self.equation(self.y.s == self.u.s)
        n = self.discrete_state("n", "1", "samples taken")
        self.update(n, n + 1)


class Chain(Component):
    """``r`` -> fast (every 1) -> slow (every 10 from 3) -> fast reader (every 1);
    a group every 2 read by one every 3 from 1 (ticks that meet only now and then)."""

    def build(self):
        self.r = RealInput("s")
        self.fast = Sampler(1, group="fast")
        self.slow = Sampler(10, 3, group="slow")
        self.back = Sampler(1, group="fast")  # the fast group again, reading the slow one
        self.even = Sampler(2, group="even")
        self.odd = Sampler(3, 1, group="odd")
        self.connect(self.fast.y, self.slow.u)
        self.connect(self.slow.y, self.back.u)
        self.connect(self.even.y, self.odd.u)
        for name, sub in (("slow_of_fast", self.slow), ("fast_of_slow", self.back),
                          ("odd_of_even", self.odd)):  # fmt: skip
            self.connect(sub.y, self.add(name, RealOutput("s")))
        self.connect(self.r, self.fast.u)
        self.connect(self.r, self.even.u)


@pytest.fixture(scope="module")
def chain() -> System:
    return flatten(Chain(), "chain")


@pytest.fixture(scope="module")
def run(chain):
    return simulate(chain, 0.06, dt=BASE, inputs={"r": lambda t: t})


def _ticks(every, offset, n):
    return [k for k in range(n) if k % every == offset]


def test_the_groups_and_the_held_signals(chain):
    disc = chain.discrete
    assert disc.Ts == BASE
    got = {g.name: (g.every, g.offset) for g in disc.groups}
    assert got == {"fast": (1, 0), "slow": (10, 3), "even": (2, 0), "odd": (3, 1)}
    # the slower group reads the fast one at its own ticks (an equation); the fast reader
    # and the odd group read held copies, states of their writers' groups
    held = {g.name: [s for s in g.states if s.endswith("_held")] for g in disc.groups}
    assert held == {"fast": [], "slow": ["slow_y_held"], "even": ["even_y_held"], "odd": []}
    again = System.from_json(chain.to_json())
    assert again.discrete.rates == disc.rates and again.hash == chain.hash


def test_every_group_runs_at_its_hand_computed_ticks(run):
    n = len(run.t)
    for name, every, offset in (("fast", 1, 0), ("slow", 10, 3), ("even", 2, 0), ("odd", 3, 1)):
        # the state after tick k counts the group's ticks before k (z_k)
        expected = [sum(1 for j in _ticks(every, offset, n) if j < k) for k in range(n)]
        np.testing.assert_array_equal(run[f"{name}_n"], expected, err_msg=name)


def _latest(ticks, k, r, start=-1.0, strictly=True):
    before = [j for j in ticks if (j < k if strictly else j <= k)]
    return r[before[-1]] if before else start


def test_a_slower_group_reads_the_faster_one_at_its_own_tick(run):
    r, n = run["r"], len(run.t)
    slow = _ticks(10, 3, n)
    # slow.y = slow.u = fast.y at the slow tick itself (no delay), held in between
    expected = [_latest(slow, k, r, strictly=False) for k in range(n)]
    np.testing.assert_array_equal(run["slow_of_fast"], expected)
    assert run["slow_of_fast"][3] == r[3] and run["slow_of_fast"][12] == r[3]


def test_a_faster_group_reads_the_slower_ones_output_from_the_next_base_tick(run):
    r, n = run["r"], len(run.t)
    slow = _ticks(10, 3, n)
    expected = [_latest(slow, k, r) for k in range(n)]
    np.testing.assert_array_equal(run["fast_of_slow"], expected)
    # the value the slow group takes at 13 ms reaches the fast group at 14 ms
    assert run["fast_of_slow"][13] == r[3] and run["fast_of_slow"][14] == r[13]


def test_groups_whose_ticks_meet_now_and_then_read_held_values(run):
    r, n = run["r"], len(run.t)
    even, odd = _ticks(2, 0, n), _ticks(3, 1, n)
    at_odd = [_latest(even, k, r) for k in odd]  # what the odd group read at its ticks
    got = run["odd_of_even"]
    for k in range(n):
        last = [j for j in odd if j <= k]
        want = at_odd[len(last) - 1] if last else -1.0
        assert got[k] == want, k


class Step(Component):
    """A step through a slow group (every 10 from 3) into a fast one (every 1)."""

    def build(self):
        self.r = RealInput("s")
        self.slow = Sampler(10, 3, group="slow")
        self.fast = Sampler(1, group="fast")
        self.y = RealOutput("s")
        self.connect(self.r, self.slow.u)
        self.connect(self.slow.y, self.fast.u)
        self.connect(self.fast.y, self.y)


@pytest.mark.parametrize("t_step", [0.0137, 0.0225, 0.0230])
def test_a_step_through_a_slow_group_arrives_one_base_tick_after_the_slow_tick(t_step):
    # analytic: the slow group samples the step at its first tick at or after t_step
    # (ticks 3, 13, 23, ... ms); the fast group sees it from the next base tick on
    k_slow = next(k for k in range(3, 100, 10) if k * BASE >= t_step - 1e-12)
    res = simulate(flatten(Step(), "step"), 0.05, dt=BASE,
                   inputs={"r": lambda t: 1.0 if t >= t_step - 1e-12 else 0.0})  # fmt: skip
    y = res["y"]
    first = int(np.argmax(y > 0.5))
    assert first == k_slow + 1
    # before: the hold's start (the slow output's start), then the 0 sampled at 3 ms
    np.testing.assert_array_equal(y[:first], [-1.0] * 4 + [0.0] * (first - 4))
    assert np.all(y[first:] == 1.0)


class Skewed(Component):
    def __init__(self, periods, offsets=(0.0, 0.0), groups=(None, None), **kw):
        self.cfg = (periods, offsets, groups)
        super().__init__(**kw)

    def build(self):
        (ta, tb), (oa, ob), (ga, gb) = self.cfg
        self.r = RealInput()
        self.a = DiscretePI(ta)
        self.b = DiscretePI(tb)
        self.a.sample(ta, offset=oa, group=ga)
        self.b.sample(tb, offset=ob, group=gb)
        self.plant = FirstOrder()
        for c in (self.a, self.b):
            self.connect(self.r, c.r)
            self.connect(self.plant.y, c.y_m)
        self.connect(self.a.u, self.plant.u)
        self.connect(self.b.u, self.a.u_ff)


def test_base_period_is_the_common_divisor_of_periods_and_offsets():
    model = flatten(Skewed((1e-3, 1.5e-3), (0.0, 2.5e-4)))
    disc = model.discrete
    assert disc.Ts == pytest.approx(2.5e-4, rel=1e-15)
    assert {(g.every, g.offset) for g in disc.groups} == {(4, 0), (6, 1)}
    assert {g.name for g in disc.groups} == {"every_4", "every_6_from_1"}


@pytest.mark.parametrize(
    ("periods", "offsets", "match"),
    [
        (
            (1e-3, math.sqrt(2) * 1e-3),
            (0, 0),
            r"period 0\.00141421356237 s of 'b' and the sample period 0\.001 s of 'a'",
        ),
        (
            (1e-3, 2e-3),
            (0, 1e-3 / math.pi),
            r"period 0\.001 s of 'a' and the sample offset 0\.000318309886184 s of 'b'",
        ),
    ],
)
def test_periods_without_a_common_base_are_refused_with_the_numbers(periods, offsets, match):
    with pytest.raises(MultirateError, match=match):
        flatten(Skewed(periods, offsets))


def test_one_group_name_for_two_schedules_is_refused():
    with pytest.raises(MultirateError, match=r"rate group 'loop' is given to samples every 1"):
        flatten(Skewed((1e-3, 2e-3), groups=("loop", "loop")))


def test_one_period_stays_a_single_rate_controller():
    model = flatten(Skewed((1e-3, 1e-3)))
    assert model.discrete.Ts == 1e-3 and model.discrete.rates == ()
    assert not any(s.name.endswith("_held") for s in model.discrete.states)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"Ts": 1e-3, "offset": 1e-3}, r"offset 0\.001 s must lie in \[0, Ts = 0\.001 s\)"),
        ({"Ts": 1e-3, "offset": -1e-4}, r"offset -0\.0001 s must lie in"),
        ({"Ts": float("nan")}, r"sample period must be > 0, got nan"),
        ({"Ts": 1e-3, "group": "fast loop"}, r"rate group name 'fast loop' must be a C identifier"),
    ],
)
def test_bad_sampling_declarations_are_refused_by_name(kwargs, match):
    class Bad(Component):
        def build(self):
            self.sample(**kwargs)

    with pytest.raises(DeclarationError, match=match):
        Bad()
