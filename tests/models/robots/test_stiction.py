"""Arm plants with stiction (the MSL BearingFriction modes per joint).

References: a stuck joint has ``q'' = 0`` exactly while the friction torque it needs stays
within the static limit ``|G| Ts`` (Otter, Elmqvist and Mattsson, CACSD 1999); a joint of a
SCARA with vertical axes at rest needs exactly the drive torque (no gravity, no Coriolis
term at rest), so a ramp ``tau = k t`` breaks it away at ``t = |G| Ts / k``; with every
joint sliding in one direction the plant is the smooth plant's Coulomb law (the existing
``scara`` plant, itself checked against Robotics Toolbox for Python's ``rne``).
"""

import numpy as np
import pytest

from mbd.catalog import load
from mbd.models.robots.library import puma560, scara
from mbd.simulation import simulate


def _holding(arm, q0):
    g = arm.gravity(q0)
    return {f"tau{i + 1}": float(g[i]) for i in range(arm.n)}


def _limit(arm, i, forward=True):
    link = arm.links[i]
    return abs(link.G) * (link.Tc[0] if forward else link.Tc[1])


@pytest.mark.parametrize("fraction", [0.0, 0.5, 0.999])
def test_a_scara_joint_below_its_static_limit_stays_stuck(fraction):
    arm, model = scara(), load("scara_stiction")
    inputs = _holding(arm, np.zeros(4))
    inputs["tau1"] = fraction * _limit(arm, 0)
    inputs["tau2"] = -fraction * abs(_limit(arm, 1, forward=False))
    res = simulate(model, 1.0, dt=1e-2, inputs=inputs)
    assert [ev for ev in res.events if ev.modes_after != ev.modes_before] == []
    for i in range(1, 5):
        assert np.max(np.abs(res[f"qd{i}"])) <= 1e-9
        assert np.max(np.abs(res[f"q{i}"])) <= 1e-9
        assert np.all(res[f"mode_q{i}"] == 0)
    # the friction holds exactly the torque the joint is given
    np.testing.assert_allclose(res["friction_q1"], inputs["tau1"], rtol=1e-12)
    np.testing.assert_allclose(res["friction_q3"], 0, atol=1e-9)  # gravity is compensated


@pytest.mark.parametrize("sign", [1, -1], ids=["forward", "backward"])
def test_a_ramp_torque_breaks_a_scara_joint_away_at_the_analytic_time(sign):
    arm, model = scara(), load("scara_stiction")
    k = 2.0  # N m / s
    inputs = _holding(arm, np.zeros(4))
    inputs["tau1"] = lambda t: sign * k * t
    t_break = abs(_limit(arm, 0, forward=sign > 0)) / k
    res = simulate(model, 1.0, dt=1e-3, inputs=inputs)
    first = next(ev for ev in res.events if ev.modes_after != ev.modes_before)
    assert first.t == pytest.approx(t_break, rel=1e-9)
    assert first.causes == ("stiction_q1",)
    assert first.modes_after["mode_q1"] == sign
    before = res.t < t_break - 1e-9
    assert np.max(np.abs(res["qd1"][before])) <= 1e-9
    after = res.t > t_break + 1e-3
    assert np.all(sign * res["qd1"][after] > 0)


def test_with_every_joint_sliding_the_stiction_plant_is_the_coulomb_plant():
    arm = scara()
    inputs = _holding(arm, np.zeros(4))
    for i, push in enumerate([3.0, 2.0, 5.0, 0.3]):
        inputs[f"tau{i + 1}"] += push  # beyond every static limit: all slide forward
    stuck = simulate(load("scara_stiction"), 0.3, dt=1e-3, inputs=inputs, rtol=1e-11)
    smooth = simulate(load("scara"), 0.3, dt=1e-3, inputs=inputs, method="cvodes")
    assert all(stuck[f"mode_q{i}"][-1] == 1 for i in range(1, 5))
    for i in range(1, 5):
        np.testing.assert_allclose(stuck[f"q{i}"], smooth[f"q{i}"], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(stuck[f"qd{i}"], smooth[f"qd{i}"], rtol=1e-6, atol=1e-8)


def test_a_puma_held_against_gravity_stays_stuck_and_falls_without_the_drive():
    arm, model = puma560(), load("puma560_stiction")
    q0 = np.array([0, np.pi / 4, -np.pi, 0, np.pi / 4, 0])
    x0 = {f"q{i + 1}": float(v) for i, v in enumerate(q0)}
    inputs = _holding(arm, q0)
    inputs["tau2"] += 0.5 * _limit(arm, 1)
    res = simulate(model, 0.5, dt=1e-2, inputs=inputs, x0=x0)
    assert [ev for ev in res.events if ev.modes_after != ev.modes_before] == []
    for i in range(6):
        assert np.max(np.abs(res[f"qd{i + 1}"])) <= 1e-9
    # without the drive, gravity on joint 2 exceeds its static limit: it slides at t = 0
    inputs["tau2"] = 0.0
    res = simulate(model, 0.05, dt=1e-3, inputs=inputs, x0=x0)
    assert res["mode_q2"][1] != 0 and abs(res["qd2"][-1]) > 1e-3
