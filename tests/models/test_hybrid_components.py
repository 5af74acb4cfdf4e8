"""Events written in component equations (held relations, modes, when/pre/reinit, noEvent).

References: the closed-form solutions of ``test_hybrid.py`` (bouncing ball: Newton's impact
law; stick-slip: Karnopp's belt, phase by phase) and the hand-written event models of
``mbd.models.hybrid``, a second implementation of the same physics directly in the event
IR; the backlash drive against the elastic impact of two rigid bodies through a linear
spring (free flight at constant speeds; contact lasting half a period of the two-body
oscillator, ``pi sqrt(J_red / c)``; momentum and kinetic energy conserved, so the relative
speed reverses: Goldsmith, *Impact*, 1960, Ch. 1 and Ch. 4).
"""

import math

import casadi as ca
import numpy as np
import pytest
from hybrid_references import ball_impacts, stick_slip_phases

from mbd.catalog import load
from mbd.models import DeclarationError, RealInput, RealOutput, flatten
from mbd.models.component import Component, der
from mbd.models.hybrid import bouncing_ball, stick_slip
from mbd.models.hybrid_components import bouncing_ball_when, stick_slip_modes, stick_slip_parts
from mbd.models.relations import abs_, assign, if_else, max_, min_, no_event, pre, reinit, sign
from mbd.simulation import simulate


def test_the_flattened_ball_bounces_at_the_analytic_times_and_like_the_hand_written_model():
    h0, e, g = 1.0, 0.8, 9.81
    times, speeds, _ = ball_impacts(h0, e, g, 11)
    stop = (times[-2] + times[-1]) / 2
    model = bouncing_ball_when(h0=h0, e=e)
    assert model.continuous.has_events
    res = simulate(model, stop, dt=1e-4)
    impacts = [ev for ev in res.events if ev.modes_after["impacts"] != ev.modes_before["impacts"]]
    assert [ev.modes_after["impacts"] for ev in impacts] == list(range(1, 11))
    got = np.array([ev.t for ev in impacts])
    np.testing.assert_allclose(got, times[:10], rtol=1e-6)
    before = np.array([ev.states_before["v"] for ev in impacts])
    after = np.array([ev.states_after["v"] for ev in impacts])
    np.testing.assert_allclose(-before, speeds[:10], rtol=1e-6)
    np.testing.assert_allclose(after**2 / before**2, e**2, rtol=1e-12)  # energy loss
    hand = simulate(bouncing_ball(h0=h0, e=e), stop, dt=1e-4)
    hand_t = [ev.t for ev in hand.events if ev.causes == ("floor",)]
    np.testing.assert_allclose(got, hand_t, rtol=1e-9)
    # between impacts: free flight, h'' = -g
    t, h = res.t, res["h"]
    k = (t > got[2] + 1e-6) & (t < got[3] - 1e-6)
    exact = after[2] * (t[k] - got[2]) - g / 2 * (t[k] - got[2]) ** 2
    np.testing.assert_allclose(h[k], exact, atol=1e-9)


@pytest.mark.parametrize(
    "params",
    [{}, {"m": 2.0, "k": 50.0, "F_s": 2.5, "F_c": 1.5, "v_belt": 0.1}],
    ids=["default", "heavier"],
)
def test_stick_slip_written_with_modes_equals_the_analytic_and_hand_written_solutions(params):
    model = stick_slip_modes(**params)
    values = {p.name: p.value for p in model.parameters}
    m, k, F_s, F_c, v_b = (values[n] for n in ("m", "k", "F_s", "F_c", "v_belt"))
    stop = 5.0
    phases = stick_slip_phases(m, k, F_s, F_c, v_b, 0.0, 0.0, -1, stop)
    res = simulate(model, stop, dt=1e-3)
    switches = [
        ev
        for ev in res.events
        if ev.modes_after["friction_mode"] != ev.modes_before["friction_mode"]
    ]
    ends = [p[1] for p in phases if p[1] < stop]
    assert len(switches) == len(ends) >= 7
    got = np.array([ev.t for ev in switches])
    np.testing.assert_allclose(got, ends, rtol=1e-6)
    assert [ev.modes_after["friction_mode"] for ev in switches] == [
        p[2] for p in phases[1 : len(switches) + 1]
    ]
    hand = simulate(stick_slip(**params), stop, dt=1e-3)
    hand_t = [ev.t for ev in hand.events if ev.modes_after != ev.modes_before]
    np.testing.assert_allclose(got, hand_t, rtol=1e-9)
    t = res.t
    for t0, t1, mode, x0, _ in phases:
        inside = (t > t0 + 1e-9) & (t < min(t1, stop) - 1e-9)
        assert np.all(res["friction_mode"][inside] == mode)
        if mode == 0:  # stuck: with the belt
            assert np.max(np.abs(res["v"][inside] - v_b)) <= 1e-9
            np.testing.assert_allclose(res["x"][inside], x0 + v_b * (t[inside] - t0), atol=1e-9)
        else:
            assert np.all(res["friction"][inside] == F_c)


def test_backlash_drive_free_flight_and_elastic_contact_equal_the_two_body_impact():
    J_m, n, b, c, J_l, w0 = 1e-4, 10.0, 0.01, 1e4, 0.05, 10.0
    model = load("backlash_drive", w_motor0=w0)
    assert model.continuous.has_events
    res = simulate(model, 0.04, dt=1e-5)
    I1 = n * n * J_m  # the motor's inertia seen at the gear output
    J_red = I1 * J_l / (I1 + J_l)
    contact = math.pi * math.sqrt(J_red / c)
    starts = [
        ev.t for ev in res.events if sum(ev.modes_after.values()) > sum(ev.modes_before.values())
    ]
    ends = [
        ev.t for ev in res.events if sum(ev.modes_after.values()) < sum(ev.modes_before.values())
    ]
    assert len(starts) >= 3 and len(ends) >= 3
    # free flight across half the gap at the gear output's speed w0 / n
    assert starts[0] == pytest.approx(b / 2 / (w0 / n), rel=1e-9)
    np.testing.assert_allclose(np.array(ends[:3]) - np.array(starts[:3]), contact, rtol=1e-7)
    # after the first contact: the elastic impact of two bodies (u1 the gear output speed)
    u1, u2 = w0 / n, 0.0
    u1_after = ((I1 - J_l) * u1 + 2 * J_l * u2) / (I1 + J_l)
    u2_after = (2 * I1 * u1 + (J_l - I1) * u2) / (I1 + J_l)
    t = res.t
    flight = (t > ends[0] + 1e-6) & (t < starts[1] - 1e-6)
    assert flight.sum() > 10
    np.testing.assert_allclose(res["motor_w"][flight] / n, u1_after, rtol=1e-8)
    np.testing.assert_allclose(res["load_w"][flight], u2_after, rtol=1e-8, atol=1e-12)
    # the second flight crosses the whole gap b at the relative speed
    assert starts[1] - ends[0] == pytest.approx(b / abs(u1_after - u2_after), rel=1e-7)
    # momentum and energy conserved over the whole run (through contacts too)
    momentum = n * J_m * res["motor_w"] + J_l * res["load_w"]
    np.testing.assert_allclose(momentum, n * J_m * w0, rtol=1e-9)
    phi = res["backlash_phi_rel"]
    gap = np.maximum(np.abs(phi) - b / 2, 0)
    energy = 0.5 * J_m * res["motor_w"] ** 2 + 0.5 * J_l * res["load_w"] ** 2 + 0.5 * c * gap**2
    np.testing.assert_allclose(energy, 0.5 * J_m * w0**2, rtol=1e-8)
    assert np.all(res["backlash_tau"][gap == 0] == 0)


class _Rectifier(Component):
    """x' = 1 from x(0) = -1; outputs through each event-generating function."""

    def __init__(self, wrap=lambda e: e, **mods):
        self.wrap = wrap
        super().__init__(**mods)

    def build(self):
        x = self.variable("x", "1", start=-1.0, fixed=True)
        self.equation(der(x) == 1)
        self.y = RealOutput()
        self.a, self.s, self.lo, self.hi = RealOutput(), RealOutput(), RealOutput(), RealOutput()
        self.equation(self.y.s == self.wrap(if_else(x > 0, x, 0)))
        self.equation(self.a.s == self.wrap(abs_(x - 0.5)))
        self.equation(self.s.s == self.wrap(sign(x - 0.25)))
        self.equation(self.lo.s == self.wrap(min_(x, 0.75)))
        self.equation(self.hi.s == self.wrap(max_(x, -0.5)))


def test_relations_abs_sign_min_max_are_located_and_no_event_removes_them():
    model = flatten(_Rectifier())
    ev = model.continuous.events
    assert len(ev.indicators) == 6  # x > 0, x - 0.5 >= 0, x - 0.25 > 0 and < 0, min, max
    res = simulate(model, 3.0, dt=1e-2)
    crossings = sorted({round(e.t, 12) for e in res.events if e.kind == "state"})
    np.testing.assert_allclose(crossings, [0.5, 1.0, 1.25, 1.5, 1.75], rtol=1e-12)
    x = res.t - 1
    np.testing.assert_allclose(res["y"], np.maximum(x, 0), atol=1e-12)
    np.testing.assert_allclose(res["a"], np.abs(x - 0.5), atol=1e-12)
    np.testing.assert_allclose(res["lo"], np.minimum(x, 0.75), atol=1e-12)
    np.testing.assert_allclose(res["hi"], np.maximum(x, -0.5), atol=1e-12)
    away = np.abs(x - 0.25) > 1e-9  # at the switching instant itself both values are right
    np.testing.assert_array_equal(res["s"][away], np.sign(x - 0.25)[away])
    plain = flatten(_Rectifier(wrap=no_event))
    assert plain.continuous.events is None  # the relations are taken literally
    res2 = simulate(plain, 3.0, dt=1e-2)
    for out in ("y", "a", "s", "lo", "hi"):
        np.testing.assert_allclose(res2[out][away], res[out][away], atol=1e-9)


def test_when_fires_once_per_rising_edge_and_pre_reads_the_mode_before():
    class Counter(Component):
        def build(self):
            t = self.variable("t", "s", fixed=True)
            self.equation(der(t) == 1)
            phase = self.variable("phase", "1", fixed=True)
            self.equation(der(phase) == ca.cos(2 * ca.pi * t))  # sin(2 pi t) / (2 pi)
            n = self.mode_variable("n", 0)
            self.when(phase > 0.1 / (2 * math.pi), assign(n, pre(n) + 1))
            self.y = RealOutput()
            self.equation(self.y.s == n)

    res = simulate(flatten(Counter()), 3.0, dt=1e-2)
    rises = [e.t for e in res.events if e.modes_after["n"] != e.modes_before["n"]]
    first = math.asin(0.1) / (2 * math.pi)
    np.testing.assert_allclose(rises, [first, first + 1, first + 2], rtol=1e-9)
    assert res["y"][-1] == 3


def test_the_event_surface_refuses_what_has_no_meaning():
    class Equal(Component):
        def build(self):
            x = self.variable("x", fixed=True)
            self.equation(der(x) == if_else(x == 1, 1, 0))

    with pytest.raises(DeclarationError, match="== or !="):
        Equal()

    class NotAState(Component):
        def build(self):
            x = self.variable("x", fixed=True)
            w = self.variable("w")
            self.equation(der(x) == 1)
            self.equation(w == 2 * x)
            self.when(x > 1, reinit(w, 0))

    with pytest.raises(DeclarationError, match="reinit\\(w, ...\\): 'w' is not a state"):
        flatten(NotAState())

    class Sampled(Component):
        def build(self):
            self.sample(0.01)
            self.u = RealInput()
            z = self.discrete_state("z")
            self.update(z, z + 1)
            self.mode_variable("m", 0)

    class Top(Component):
        def build(self):
            self.ctrl = Sampled()
            self.u = RealInput()
            self.connect(self.u, self.ctrl.u)

    with pytest.raises(DeclarationError, match="modes and when-clauses belong to continuous"):
        flatten(Top())


def _sliding_sign_changes(res, mode):
    """Events where the element's sliding direction (sign of its mode) changed."""
    return [
        ev for ev in res.events if np.sign(ev.modes_after[mode]) != np.sign(ev.modes_before[mode])
    ]


@pytest.mark.parametrize(
    "params",
    [{}, {"m": 2.0, "k": 50.0, "F_s": 2.5, "F_c": 1.5, "v_belt": 0.1}],
    ids=["default", "heavier"],
)
def test_stick_slip_from_library_parts_with_a_stiction_element_equals_the_analytic_solution(
    params,
):
    model = stick_slip_parts(**params)
    values = {"m": 1.0, "k": 100.0, "F_s": 3.0, "F_c": 2.0, "v_belt": 0.1} | params
    m, k, F_s, F_c, v_b = (values[n] for n in ("m", "k", "F_s", "F_c", "v_belt"))
    stop = 5.0
    phases = stick_slip_phases(m, k, F_s, F_c, v_b, 0.0, 0.0, -1, stop)
    res = simulate(model, stop, dt=1e-3)
    switches = _sliding_sign_changes(res, "friction_stick_mode")
    ends = [p[1] for p in phases if p[1] < stop]
    assert len(switches) == len(ends) >= 7
    np.testing.assert_allclose([ev.t for ev in switches], ends, rtol=1e-6)
    hand = simulate(stick_slip(**params), stop, dt=1e-3)
    hand_t = [ev.t for ev in hand.events if ev.modes_after != ev.modes_before]
    np.testing.assert_allclose([ev.t for ev in switches], hand_t, rtol=1e-9)
    t = res.t
    for t0, t1, mode, x0, _ in phases:
        inside = (t > t0 + 1e-6) & (t < min(t1, stop) - 1e-6)
        assert np.all(np.sign(res["friction_stick_mode"][inside]) == mode)
        if mode == 0:  # stuck: with the belt, to 1e-9
            assert np.max(np.abs(res["mass_v"][inside] - v_b)) <= 1e-9
            np.testing.assert_allclose(
                res["mass_s"][inside], x0 + v_b * (t[inside] - t0), atol=1e-9
            )
        else:
            np.testing.assert_allclose(res["friction_f"][inside], mode * F_c, rtol=1e-12)


class _Flywheel(Component):
    """A flywheel coasting on a RotationalStiction bearing, or pushed by a ramp torque."""

    def build(self):
        from mbd.models.library.friction import RotationalStiction
        from mbd.models.library.rotational import Fixed, Inertia, TorqueSource

        self.tau = RealInput("N.m")
        self.w = RealOutput("rad/s")
        self.housing, self.drive = Fixed(), TorqueSource()
        self.wheel = Inertia(J=0.5)
        self.bearing = RotationalStiction(F_C=0.2, F_S=0.3, F_v=0.0)
        self.connect(self.housing.flange, self.bearing.flange_a)
        self.connect(self.bearing.flange_b, self.wheel.flange_a)
        self.connect(self.tau, self.drive.tau)
        self.connect(self.drive.flange, self.wheel.flange_b)
        self.equation(self.w.s == self.wheel.w)


def test_a_flywheel_on_a_stiction_bearing_coasts_to_the_analytic_stop_and_stays_stuck():
    J, F_C = 0.5, 0.2
    w0 = 1.0
    model = flatten(_Flywheel(**{"wheel.w": w0, "wheel.phi": 0.0, "bearing.stick_mode": 1}))
    res = simulate(model, 5.0, dt=1e-3, inputs={"tau": 0.0})
    t_stop = J * w0 / F_C  # Coulomb deceleration F_C / J
    stops = _sliding_sign_changes(res, "bearing_stick_mode")
    assert len(stops) == 1 and stops[0].t == pytest.approx(t_stop, rel=1e-9)
    assert stops[0].modes_after["bearing_stick_mode"] == 0
    t = res.t
    np.testing.assert_allclose(res["w"][t < t_stop], w0 - F_C / J * t[t < t_stop], atol=1e-10)
    assert np.max(np.abs(res["w"][t > t_stop])) <= 1e-9  # stuck, no torque: stays


def test_a_ramp_torque_breaks_the_stiction_bearing_away_at_the_analytic_time():
    J, F_C, F_S, k = 0.5, 0.2, 0.3, 0.5
    model = flatten(_Flywheel(**{"wheel.w": 0.0, "wheel.phi": 0.0}))
    res = simulate(model, 2.0, dt=1e-3, inputs={"tau": lambda t: k * t})
    t_b = F_S / k
    starts = _sliding_sign_changes(res, "bearing_stick_mode")
    assert starts[0].t == pytest.approx(t_b, rel=1e-9)
    assert starts[0].modes_after["bearing_stick_mode"] == 2  # starting forward
    t = res.t
    assert np.max(np.abs(res["w"][t < t_b])) <= 1e-12
    after = t > t_b + 1e-6
    exact = (k / 2 * (t[after] ** 2 - t_b**2) - F_C * (t[after] - t_b)) / J
    np.testing.assert_allclose(res["w"][after], exact, rtol=1e-8, atol=1e-10)
