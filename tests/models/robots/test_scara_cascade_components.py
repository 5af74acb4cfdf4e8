"""The SCARA cascade built from sampled components against the hand-written IR.

Reference: ``scara_cascade_multirate``, written directly as a multi-rate Discrete
partition (its rate groups, held signals and laws stated by hand), is a second
implementation of the same controller.  The component model must give the same rate
groups, the same update and output functions bit for bit (up to the names of its
states) and the same closed-loop simulation bit for bit.
"""

import re

import numpy as np
import pytest

from mbd.catalog import load
from mbd.simulation import simulate

#: component state name -> the hand-written model's
RENAMES = (
    (r"current_q(\d)_I_i", r"I_i\1"),
    (r"speed_q(\d)_I_v", r"I_v\1"),
    (r"speed_q(\d)_i_ref_held", r"i_ref\1"),
    (r"position_q(\d)_v_ref_held", r"v_ref\1"),
    (r"feed_forward_tau_ff(\d)_held", r"tau_ff\1"),
)


def _hand_name(name: str) -> str:
    for pattern, repl in RENAMES:
        if re.fullmatch(pattern, name):
            return re.sub(pattern, repl, name)
    raise AssertionError(f"unexpected state {name}")


@pytest.fixture(scope="module")
def models():
    return load("scara_cascade_components"), load("scara_cascade_multirate")


def test_same_rate_groups_and_signals(models):
    comp, hand = models
    a, b = comp.discrete, hand.discrete
    assert a.Ts == b.Ts == 1e-4
    assert a.input_names == b.input_names and a.output_names == b.output_names
    assert [p.name for p in comp.parameters] == [p.name for p in hand.parameters]
    assert len(a.states) == len(b.states)
    starts = {s.name: s.start for s in b.states}
    for s in a.states:
        assert s.start == starts[_hand_name(s.name)], s.name
    groups = {g.name: g for g in b.groups}
    for g in a.groups:
        h = groups.pop(g.name)
        assert (g.every, g.offset, g.outputs) == (h.every, h.offset, h.outputs)
        assert sorted(_hand_name(s) for s in g.states) == sorted(h.states), g.name
    assert groups == {}


def test_same_update_and_output_functions_bit_for_bit(models):
    comp, hand = models
    a, b = comp.discrete, hand.discrete
    perm = [b.state_names.index(_hand_name(n)) for n in a.state_names]
    rng = np.random.default_rng(17)
    u0 = np.array([s.start for s in b.inputs])
    for _ in range(40):
        z = rng.normal(size=len(b.states)) * 2.0
        u = u0 + rng.normal(size=len(u0))
        p = hand.p0 * (1 + 0.1 * rng.normal(size=len(hand.p0)))
        assert np.array_equal(a.F(z[perm], u, p).full().ravel(), b.F(z, u, p).full().ravel()[perm])
        assert np.array_equal(a.G(z[perm], u, p).full().ravel(), b.G(z, u, p).full().ravel())


@pytest.mark.slow
def test_same_closed_loop_simulation_bit_for_bit(models):
    comp, hand = models
    ra, rb = simulate(comp, 0.03), simulate(hand, 0.03)
    assert ra.meta["dt"] == rb.meta["dt"] == 1e-4
    for name in [*hand.output_names, *hand.continuous.state_names]:
        np.testing.assert_array_equal(ra[name], rb[name], err_msg=name)
    for name in comp.discrete.state_names:
        np.testing.assert_array_equal(ra[name], rb[_hand_name(name)], err_msg=name)
    # the window is not trivial: the vertical axis moves under a varying voltage
    assert np.ptp(rb["q3"]) > 1e-6 and np.ptp(rb["u3"]) > 1e-3
