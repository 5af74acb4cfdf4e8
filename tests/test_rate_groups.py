"""Rate groups of the IR: validation, JSON round trip, hash, and the MIL schedule."""

from __future__ import annotations

import json

import casadi as ca
import pytest
from multirate_systems import TS, check_schedule, counting_controller

from mbd.simulation import simulate
from mbd.system import Discrete, InconsistentSystem, RateGroup, Signal, System


def test_mil_runs_each_group_at_its_ticks():
    check_schedule(simulate(counting_controller(), 12 * TS, inputs={"u": 0.5}))


def test_a_wrong_offset_breaks_the_schedule_check():
    shifted = counting_controller(
        [
            RateGroup("fast", 1, 0, states=["k"], outputs=["y_fast"]),
            RateGroup("a", 2, 0, states=["last_a", "runs_a"], outputs=["y_a"]),
            RateGroup("b", 5, 2, states=["last_b", "runs_b"], outputs=["y_b"]),
        ]
    )
    with pytest.raises(AssertionError, match="last_a"):
        check_schedule(simulate(shifted, 12 * TS, inputs={"u": 0.5}))


def test_groups_are_rate_monotonic_and_repeat_at_the_hyperperiod():
    disc = counting_controller().discrete
    rates = [RateGroup("slow", 4, 1, states=["k"]), RateGroup("mid", 2, 0, outputs=["y"])]
    d2 = Discrete(disc.states[:1], (), (Signal("y"),), TS, disc.F, disc.G, rates)
    assert [g.name for g in d2.groups] == ["mid", "slow"]
    assert disc.hyperperiod == 10
    assert [g.name for g in disc.groups] == ["fast", "a", "b"]


def test_json_round_trip_keeps_the_groups_and_the_hash():
    sys_ = counting_controller()
    back = System.from_json(sys_.to_json())
    assert back.discrete.rates == sys_.discrete.rates
    assert back.hash == sys_.hash
    k = ca.SX.sym("k")
    single = System("single", discrete=Discrete.from_sx(
        Ts=TS, states=["k"], inputs=[], outputs=["y"], z=k, u=[], p=[], z_next=k + 1, y=0
    ))  # fmt: skip
    assert "rates" not in single.to_dict()["discrete"]  # single-rate JSON (and hash) as before
    assert System.from_json(single.to_json()).hash == single.hash


@pytest.mark.parametrize(
    "rates, message",
    [
        ([("fast", 1, 0, ["k"], ["y_fast"]), ("a", 2, 1, ["last_a", "runs_a", "k"], ["y_a"]),
          ("b", 5, 2, ["last_b", "runs_b"], ["y_b"])],
         "state 'k' belongs to rate groups 'fast' and 'a'"),
        ([("fast", 1, 0, ["k"], ["y_fast"]), ("a", 2, 1, ["last_a"], ["y_a"]),
          ("b", 5, 2, ["last_b", "runs_b"], ["y_b"])],
         "state 'runs_a' belongs to no rate group"),
        ([("fast", 1, 0, ["k", "nope"], ["y_fast"])], "lists state 'nope'"),
        ([("fast", 1, 0, ["k"], [])], "belongs to no rate group"),
    ],
)  # fmt: skip
def test_inconsistent_groups_are_refused_by_name(rates, message):
    groups = [RateGroup(n, e, o, states=s, outputs=y) for n, e, o, s, y in rates]
    with pytest.raises(InconsistentSystem, match=message):
        counting_controller(groups)


@pytest.mark.parametrize(
    "group, message",
    [
        ({"name": "a", "every": 2, "offset": 2, "states": ["k"]}, r"offset = 2 .* \[0, every"),
        ({"name": "a", "every": 0, "states": ["k"]}, "every = 0"),
        ({"name": "a", "every": "2", "states": ["k"]}, "not a whole number"),
        ({"name": "a", "every": 2.0, "states": ["k"]}, "not a whole number"),
        ({"name": "a b", "every": 2, "states": ["k"]}, "C identifier"),
        ({"name": "a", "states": "k"}, "list of signal names"),
        ({"name": "a", "states": ["k"], "rate": 3}, "unknown keys"),
    ],
)
def test_hostile_rate_groups_in_json_get_one_line(group, message):
    text = json.loads(counting_controller().to_json())
    text["discrete"]["rates"][0] = group
    with pytest.raises(InconsistentSystem, match=message):
        System.from_dict(text)


def test_a_hyperperiod_beyond_the_tick_counter_is_refused():
    rates = [
        RateGroup("fast", 2**20 + 1, 0, states=["k"], outputs=["y_fast"]),
        RateGroup("a", 2**20, 1, states=["last_a", "runs_a"], outputs=["y_a"]),
        RateGroup("b", 5, 2, states=["last_b", "runs_b"], outputs=["y_b"]),
    ]
    with pytest.raises(InconsistentSystem, match="repeat every"):
        counting_controller(rates)


def test_linearising_a_multirate_controller_gives_the_lifted_system_of_its_frame():
    """The frame is the hyperperiod (10 ticks); the lifted system's inputs and outputs are
    those of each tick (tests/test_lifting.py checks the matrices)."""
    sys_ = counting_controller()
    ss = sys_.linearize(u0={"u": 0.5})
    assert ss.dt == pytest.approx(10 * TS)
    assert ss.ninputs == 10 * len(sys_.inputs)
    assert ss.noutputs == 10 * len(sys_.output_names)
    assert ss.input_labels[:2] == [f"{sys_.inputs[0].name}[0]", f"{sys_.inputs[0].name}[1]"]
