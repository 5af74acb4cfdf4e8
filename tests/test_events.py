"""The event part of the System IR (mbd.events): construction, checks, JSON and hash."""

import json
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from mbd.catalog import load
from mbd.events import (
    EventsNotSupported,
    Indicator,
    TimeEvent,
    hybrid_continuous,
    require_no_events,
)
from mbd.system import InconsistentSystem, Parameter, Signal, System


def switched(**changes):
    """x' = a (mode + 1); mode toggled by a periodic time event and by x crossing 1."""
    x, m, t = ca.SX.sym("x"), ca.SX.sym("mode"), ca.SX.sym("t")
    p = ca.SX.sym("p", 2)
    spec = dict(
        states=[Signal("x", "m")],
        inputs=[],
        outputs=["x_out"],
        modes=[Signal("mode", start=0.0)],
        indicators=[Indicator("x_one", +1)],
        time_events=[TimeEvent("toggle", start=0.25, period="T")],
        x=x, u=None, p=p, m=m, t=t,
        xdot=p[0] * (m + 1), y=x, zc=x - 1,
        m_next=1 - m, x_next=ca.if_else(x >= 1, 0, x),
    )  # fmt: skip
    spec.update(changes)
    return hybrid_continuous(**spec)


def system(cont=None):
    params = [Parameter("a", 1.5, "m/s"), Parameter("T", 0.5, "s")]
    return System("switched", parameters=params, continuous=cont or switched())


def test_event_ir_round_trips_through_json_with_its_hash():
    for model in (system(), load("bouncing_ball"), load("stick_slip")):
        text = model.to_json()
        back = System.from_json(text)
        assert back.to_json() == text and back.hash == model.hash
        ev, ev2 = model.continuous.events, back.continuous.events
        assert (ev.indicators, ev.modes, ev.time_events) == (
            ev2.indicators,
            ev2.modes,
            ev2.time_events,
        )
        rng = np.random.default_rng(3)
        nx, nm = len(model.states), len(ev.modes)
        for _ in range(5):
            args = (rng.normal(size=nx), [], model.p0, rng.integers(-1, 2, nm), rng.normal())
            for name in ("zc", "h", "r"):
                a = np.array(getattr(ev, name)(*args))
                assert np.array_equal(a, np.array(getattr(ev2, name)(*args)))
    assert json.loads(system().to_json())["continuous"]["events"]["time_events"][0]["period"] == "T"


def test_ir_without_events_is_unchanged():
    """No key is added to a model without events, so its JSON and hash stay what they were."""
    model = load("dc_motor")
    d = json.loads(model.to_json())
    assert "events" not in d["continuous"]
    assert not model.continuous.has_events and model.continuous.events is None
    back = System.from_json(model.to_json())
    assert back.hash == model.hash and back.continuous.events is None
    assert back.continuous.f.n_in() == 3


def test_a_changed_event_changes_the_hash():
    base = load("bouncing_ball")
    assert load("bouncing_ball", e=0.7).hash != base.hash
    assert system().hash != system(switched(indicators=[Indicator("x_one", -1)])).hash


def test_inconsistent_events_are_refused_with_the_name():
    with pytest.raises(InconsistentSystem, match="indicator 'x_one' has direction 2"):
        system(switched(indicators=[Indicator("x_one", 2)]))
    with pytest.raises(InconsistentSystem, match="mode 'mode' starts at 0.5"):
        system(switched(modes=[Signal("mode", start=0.5)]))
    with pytest.raises(InconsistentSystem, match="names parameter 'Tp'"):
        system(switched(time_events=[TimeEvent("toggle", 0.0, "Tp")]))
    with pytest.raises(InconsistentSystem, match="'toggle'.*period -1"):
        system(switched(time_events=[TimeEvent("toggle", 0.0, -1.0)]))
    with pytest.raises(InconsistentSystem, match="names used twice: \\['mode'\\]"):
        system(switched(indicators=[Indicator("mode", 1)]))
    good = switched()
    args = [ca.SX.sym(n, good.events.zc.size1_in(i)) for i, n in enumerate("xupmt")]
    two = ca.Function("zc", args, [ca.vertcat(args[0], args[0])])
    bad = replace(good, events=replace(good.events, zc=two))
    with pytest.raises(InconsistentSystem, match="zc has inputs .* -> 2, expected"):
        system(bad)
    no_modes = ca.Function("f", args[:3], [args[0]])
    with pytest.raises(InconsistentSystem, match="f has 3 inputs .* expected 4 inputs"):
        system(replace(good, f=no_modes))
    with pytest.raises(InconsistentSystem, match="must be a C identifier"):
        system(switched(indicators=[Indicator("x-one", 1)]))


def test_stages_without_event_support_refuse_with_one_line():
    ball = load("bouncing_ball")
    with pytest.raises(EventsNotSupported, match="'bouncing_ball' has state/time events .*"
                       "linearisation does not support events"):  # fmt: skip
        ball.linear_matrices()
    with pytest.raises(EventsNotSupported, match="FMU export"):
        require_no_events(ball, "FMU export")
    require_no_events(load("dc_motor"), "FMU export")  # no events: nothing to refuse


def test_docstring_example():
    import doctest

    import mbd.events

    result = doctest.testmod(mbd.events)
    assert result.attempted > 0 and result.failed == 0
