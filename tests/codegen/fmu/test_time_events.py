"""Time events in the FMU: nextEventTime in Model Exchange, steps that end on the
instants in Co-Simulation.

The model is a first-order lag switched on at a tunable instant ``t_on`` (a once-only time
event) whose state is sampled and held every ``P`` seconds (a periodic time event, the
period a parameter too).  The reference is its closed form: ``x(t) = U (1 - exp(-(t -
t_on) / tau))`` after ``t_on`` and 0 before; ``held`` is ``x`` at the latest event instant
(``k P`` or ``t_on``).  fmpy's CVode integrates the Model Exchange FMU and must stop on
every instant the FMU announces; mbd's Dormand-Prince integrator must land on them inside
communication steps that do not.
"""

from __future__ import annotations

import math

import casadi as ca
import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from mbd.events import TimeEvent, hybrid_continuous
from mbd.system import Parameter, Signal, System

pytestmark = pytest.mark.slow  # each FMU is compiled once per session (seconds)

TAU, U, T_ON, PERIOD, STOP = 0.2, 2.0, 0.33, 0.25, 1.6


def lag_hold() -> System:
    x, m = ca.SX.sym("x"), ca.SX.sym("m", 2)
    p, t = ca.SX.sym("p", 4), ca.SX.sym("t")
    tau, u, t_on = p[0], p[1], p[2]
    cont = hybrid_continuous(
        states=[Signal("x", "V")],
        inputs=[],
        outputs=[Signal("x", "V"), Signal("held", "V")],
        modes=[Signal("on", "1", 0.0), Signal("held_value", "V", 0.0)],
        indicators=[],
        x=x,
        u=None,
        p=p,
        m=m,
        xdot=(m[0] * u - x) / tau,
        y=ca.vertcat(x, m[1]),
        zc=None,
        m_next=ca.vertcat(ca.if_else(t >= t_on, 1.0, 0.0), x),
        t=t,
        time_events=[
            TimeEvent("switch_on", start="t_on", description="the lag's input steps to U"),
            TimeEvent("sample", start=0.0, period="P", description="x is sampled and held"),
        ],
    )
    return System(
        "lag_hold",
        parameters=[
            Parameter("tau", TAU, unit="s"),
            Parameter("U", U, unit="V"),
            Parameter("t_on", T_ON, unit="s"),
            Parameter("P", PERIOD, unit="s"),
        ],
        continuous=cont,
    )


def x_exact(t, t_on=T_ON):
    t = np.asarray(t, dtype=float)
    return np.where(t >= t_on, U * (1.0 - np.exp(-(t - t_on) / TAU)), 0.0)


def instants(stop, t_on=T_ON):
    """Every event instant in (0, stop]: the samples and the switch."""
    return sorted({*(k * PERIOD for k in range(1, int(stop / PERIOD) + 1)), t_on})


def held_exact(t, t_on=T_ON):
    """``x`` at the latest instant at or before each ``t`` (the held value after it)."""
    out = []
    for tk in np.atleast_1d(t):
        last = max([0.0, *(s for s in instants(STOP + 1, t_on) if s <= tk + 1e-12)])
        out.append(float(x_exact(last, t_on)))
    return np.array(out)


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def fmi(request):
    return request.param


def _me(path, **start):
    return fmpy.simulate_fmu(
        str(path),
        fmi_type="ModelExchange",
        stop_time=STOP,
        output_interval=0.1,
        relative_tolerance=1e-10,
        start_values=start,
        output=["x", "held"],
    )


def test_model_exchange_stops_on_every_instant(exported, fmi):
    """CVode under fmpy stops exactly on each announced instant (fmpy records the point
    before and after the event at the same time), where ``held`` takes the closed-form
    ``x``; between them ``x`` is the closed form."""
    res = _me(exported("lag_hold", lag_hold, fmi))
    t = res["time"]
    events = sorted({float(tk) for tk in t[1:][np.diff(t) == 0]})
    assert events == pytest.approx(instants(STOP), abs=1e-12)
    for tk in events:
        after = np.flatnonzero(t == tk)[-1]
        assert res["held"][after] == pytest.approx(float(x_exact(tk)), rel=1e-8, abs=1e-12)
    np.testing.assert_allclose(res["x"], x_exact(t), rtol=1e-7, atol=1e-9)
    last = np.array([np.flatnonzero(t == tk)[-1] for tk in t])
    np.testing.assert_allclose(res["held"][last], held_exact(t), rtol=1e-7, atol=1e-9)


def test_a_tunable_instant_moves_its_event(exported, fmi):
    res = _me(exported("lag_hold", lag_hold, fmi), t_on=0.61)
    t = res["time"]
    events = sorted({float(tk) for tk in t[1:][np.diff(t) == 0]})
    assert events == pytest.approx(instants(STOP, 0.61), abs=1e-12)
    np.testing.assert_allclose(res["x"], x_exact(t, 0.61), rtol=1e-7, atol=1e-9)


def test_co_simulation_lands_on_the_instants_inside_its_steps(exported, opener, fmi):
    """Communication steps of 0.07 s, a grid that misses every instant: at each point
    ``x`` and the held sample are the closed form, so every event happened at its
    instant inside a step, not at the step's end."""
    o = opener(exported("lag_hold", lag_hold, fmi), fmi, "CS")
    o.initialize(cs_tolerance=1e-12)
    t, h = 0.0, 0.07
    for _ in range(int(STOP / h)):
        o.do_step(t, h)
        t += h
        x, held = o.get("x", "held")
        assert x == pytest.approx(float(x_exact(t)), rel=1e-9, abs=1e-12), t
        assert held == pytest.approx(float(held_exact(t)[0]), rel=1e-9, abs=1e-12), t


def test_co_simulation_step_ending_on_an_instant_shows_the_right_limit(exported, opener, fmi):
    """A step that ends on a sample instant handles the event there: ``held`` is already
    the new sample at that communication point, as in mbd's MIL simulation."""
    o = opener(exported("lag_hold", lag_hold, fmi), fmi, "CS")
    o.initialize(cs_tolerance=1e-12)
    o.do_step(0.0, 0.5)
    assert o.get("held")[0] == pytest.approx(float(x_exact(0.5)), rel=1e-9)
    o.do_step(0.5, 0.25)
    assert o.get("held")[0] == pytest.approx(float(x_exact(0.75)), rel=1e-9)


def test_model_exchange_time_event_calls_by_hand(exported, opener):
    """The FMI 2 calls at a time event: the next instant is announced after each event;
    an importer whose time falls a rounding short of the instant still gets the switch;
    one that steps past the instant is sent to event mode by fmi2CompletedIntegratorStep."""
    o = opener(exported("lag_hold", lag_hold, 2), 2, "ME")
    o.initialize()
    fmu = o.fmu
    *_, defined, next_time = fmu.newDiscreteStates()
    assert defined and next_time == PERIOD
    fmu.enterContinuousTimeMode()
    fmu.setTime(PERIOD)
    assert fmu.completedIntegratorStep() == (True, False)
    fmu.enterEventMode()
    *_, defined, next_time = fmu.newDiscreteStates()
    assert defined and next_time == T_ON
    fmu.enterContinuousTimeMode()
    fmu.setTime(T_ON * (1 - 1e-13))  # CVode's time, a rounding short of the instant
    assert fmu.completedIntegratorStep() == (True, False)
    fmu.enterEventMode()
    *_, defined, next_time = fmu.newDiscreteStates()
    assert o.get("on") == [1.0]
    assert defined and next_time == 2 * PERIOD
    fmu.enterContinuousTimeMode()
    fmu.setTime(0.45)  # before the next instant: no event
    assert fmu.completedIntegratorStep() == (False, False)
    fmu.setTime(0.55)  # an importer that ignored nextEventTime is sent back to it
    assert fmu.completedIntegratorStep() == (True, False)


def test_a_period_that_is_not_positive_fails_by_name(exported, opener, fmi):
    o = opener(exported("lag_hold", lag_hold, fmi), fmi, "CS")
    o.initialize()
    o.do_step(0.0, 0.1)
    o.set(P=0.0)
    with pytest.raises(FMICallException):
        o.do_step(0.1, 0.1)
    assert any("the period 'P' = 0 s of a time event must be > 0" in m for m in o.messages)


def test_the_instants_parameters_are_tunable_fmu_parameters(exported, fmi):
    md = fmpy.read_model_description(str(exported("lag_hold", lag_hold, fmi)))
    by_name = {v.name: v for v in md.modelVariables}
    for name in ("t_on", "P"):
        assert (by_name[name].causality, by_name[name].variability) == ("parameter", "tunable")
    assert md.numberOfEventIndicators == 0
    assert math.isclose(float(by_name["P"].start), PERIOD)


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_step_with_too_many_time_events_says_so_by_name(exported, opener, fmi):
    """20000 samples (P = 1e-5 s) in one communication step of 0.2 s are more than a step
    handles: the refusal names the time events and their source, and does not call them
    chattering (no state event happened)."""
    o = opener(exported("lag_hold", lag_hold, fmi), fmi, "CS")
    o.instantiate()
    o.start(P=1e-5)
    with pytest.raises(FMICallException):
        o.do_step(0.0, 0.2)
    refusal = [m for m in o.messages if "time events" in m]
    assert refusal, o.messages
    assert "(the latest of 'sample' at t = " in refusal[0], refusal[0]
    assert "and 0 state events in one step" in refusal[0], refusal[0]
    assert "chatters" not in refusal[0], refusal[0]
