"""Library models with state events against their closed-form solutions.

Bouncing ball
-------------
Free flight ``h'' = -g``; Newton's impact law ``v+ = -e v-`` (e.g. W. Goldsmith, *Impact*,
1960, Ch. 1; the Modelica and FMI Reference-FMU ``BouncingBall``).  Dropped from ``h0``
at rest, the ball hits at ``t1 = sqrt(2 h0 / g)`` with speed ``v1 = g t1``.  It leaves
impact ``k`` (``k >= 1``) with ``e^k v1`` and returns after the flight time
``2 e^k v1 / g``, so

    t_(k+1) = t1 + (2 v1 / g) (e + e^2 + ... + e^k),   |v-|_(k+1) = e^k v1,

the kinetic energy ratio across an impact is ``(e v)^2 / v^2 = e^2``, the mechanical
energy ``g h + v^2 / 2`` is constant in each flight and falls by ``e^2`` per impact, and
the impacts accumulate at ``t_inf = t1 (1 + 2 e / (1 - e))`` (Zeno; R. Goebel,
R. G. Sanfelice, A. R. Teel, "Hybrid dynamical systems", IEEE Control Systems 29(2),
2009, Sec. "Zeno solutions").

Stick-slip on a belt
--------------------
Mass ``m`` on a spring ``k`` (elongation ``x``), on a belt at constant ``v_b``, Coulomb
friction ``F_c`` and stiction ``F_s >= F_c`` (D. Karnopp, ASME J. Dyn. Sys. Meas.
Control 107, 1985; the stuck condition of the MSL ``BearingFriction``, Otter, Elmqvist
and Mattsson, CACSD 1999).

*Stuck* (``v = v_b``): ``x`` grows at ``v_b``; the needed friction force is ``k x``
(``m v' = -k x + f = 0``), so the phase ends when ``k x = F_s``, after
``(F_s / k - x_start) / v_b``.

*Sliding backward* (``v < v_b``): the friction force is ``+F_c``, so
``m x'' = -k x + F_c``: harmonic about ``x_c = F_c / k`` with ``w = sqrt(k / m)``.
From ``(xi0, v0) = (x - x_c, v)``, ``v(tau) = v0 cos(w tau) - xi0 w sin(w tau) =
C cos(w tau - delta)`` with ``C = hypot(v0, xi0 w)``, ``delta = atan2(-xi0 w, v0)``; the
slip ends at the first ``tau > 0`` with ``v(tau) = v_b``,
``w tau = delta +- acos(v_b / C) (mod 2 pi)``.  It then sticks if ``|k x| <= F_s``.

From the stuck break-away ``x = F_s / k``, ``v = v_b``, the slip lasts
``(pi + 2 atan(v_b / (w xi0))) / w`` with ``xi0 = (F_s - F_c) / k`` and ends at
``x = (2 F_c - F_s) / k`` (``|k x| <= F_s`` always holds there), so the limit cycle
sticks for ``2 (F_s - F_c) / (k v_b)``.  ``hybrid_references.stick_slip_phases`` evaluates these
formulas phase by phase; nothing in it integrates.
"""

import numpy as np
import pytest
from hybrid_references import assert_stick_slip_result, ball_impacts, stick_slip_phases

from mbd.catalog import load
from mbd.event_simulation import ChatteringError
from mbd.models.hybrid import bouncing_ball, stick_slip
from mbd.simulation import simulate


@pytest.mark.parametrize("h0,e", [(1.0, 0.8), (2.5, 0.6)])
def test_bouncing_ball_impacts_equal_the_analytic_ones(h0, e):
    g = 9.81
    times, speeds, _ = ball_impacts(h0, e, g, 11)
    res = simulate(bouncing_ball(h0=h0, e=e), (times[-2] + times[-1]) / 2, dt=1e-4)
    times, speeds = times[:10], speeds[:10]
    impacts = [ev for ev in res.events if ev.causes == ("floor",)]
    assert len(impacts) == 10
    got = np.array([ev.t for ev in impacts])
    np.testing.assert_allclose(got, times, rtol=1e-6)
    before = np.array([ev.states_before["v"] for ev in impacts])
    after = np.array([ev.states_after["v"] for ev in impacts])
    np.testing.assert_allclose(-before, speeds, rtol=1e-6)
    np.testing.assert_allclose(after**2 / before**2, e**2, rtol=1e-9)  # kinetic energy
    assert [ev.modes_after["impacts"] for ev in impacts] == list(range(1, 11))
    # energy per unit mass is conserved in each flight and drops by e^2 at each impact
    energy, t = res["energy"], res.t
    for k in range(9):
        flight = (t > got[k] + 1e-9) & (t < got[k + 1] - 1e-9)
        expected = 0.5 * (e * speeds[k]) ** 2
        np.testing.assert_allclose(energy[flight], expected, rtol=1e-8)


def test_bouncing_ball_zeno_point_is_reported_as_chattering():
    _, _, t_inf = ball_impacts(1.0, 0.8, 9.81, 1)
    with pytest.raises(ChatteringError, match="indicator 'floor'") as info:
        simulate(load("bouncing_ball"), 5.0)
    t_stop = float(str(info.value).split("t = ")[1].split(" s")[0])
    assert t_stop == pytest.approx(t_inf, abs=1e-5)


@pytest.mark.parametrize(
    "params",
    [{}, {"m": 2.0, "k": 50.0, "F_s": 2.5, "F_c": 1.5, "v_belt": 0.1}],
    ids=["default", "heavier"],
)
def test_stick_slip_phases_equal_the_analytic_solution(params):
    model = load("stick_slip")
    values = {p.name: p.value for p in model.parameters} | params
    res = simulate(model, 5.0, dt=1e-3, params=params)
    assert_stick_slip_result(res, values, 5.0)


def test_coulomb_friction_without_stiction_is_reported_as_chattering():
    """The same mass without a stuck mode: at v = v_b both sliding modes push the relative
    velocity back to zero (|k x| < F_c there), so no mode is consistent."""
    model = stick_slip(stiction=False)
    with pytest.raises(ChatteringError, match="'coulomb_slip' chatters .*'slip_velocity'") as info:
        simulate(model, 3.0)
    assert "\n" not in str(info.value) and "modes taking [-1.0, 1.0]" in str(info.value)
    # it stops at the first arrival at belt speed, the end of the first slip phase (50
    # events there, the default bound, not minutes of integration)
    first_end = stick_slip_phases(1.0, 100.0, 3.0, 2.0, 0.1, 0.0, 0.0, -1, 0.1)[0][1]
    t_stop = float(str(info.value).split("t = ")[1].split(" s")[0])
    assert t_stop == pytest.approx(first_end, rel=1e-8)
    assert "50 events within" in str(info.value)
