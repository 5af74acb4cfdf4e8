"""The dc_motor library model against analytic references."""

import control
import numpy as np
import pytest
from scipy.optimize import brentq

from mbd.catalog import load
from mbd.models.dc_motor import dc_motor
from mbd.models.library.friction import stribeck
from mbd.simulation import simulate

NO_FRICTION = {"friction.F_C": 0.0, "friction.F_S": 0.0, "friction.F_v": 0.0}


def test_listed_in_the_catalog_with_load_states():
    sys = load("dc_motor")
    assert [s.name for s in sys.states] == ["motor_inductor_i", "load_phi", "load_w"]
    assert sys.output_names == ("phi", "w", "i")
    assert sys.parameter("load_J").uncertain and sys.parameter("motor_R").uncertain


def test_frictionless_step_response_is_the_third_order_transfer_function():
    sys = dc_motor(**NO_FRICTION)
    p = {n: sys.parameter(n).value for n in sys.parameter_names}
    R, L, k, Jm, b = (p[f"motor_{n}"] for n in ("R", "L", "k", "J", "b"))
    N, JL = p["gear_ratio"], p["load_J"]
    # load speed / voltage, rotor and load lumped on the load side through the gear
    den = np.polyadd(np.polymul([L, R], [Jm * N * N + JL, b * N * N]), [k * k * N * N])
    w_tf = control.tf([k * N], den)
    t = np.linspace(0.0, 0.3, 61)
    ref = control.step_response(12.0 * w_tf, t).outputs.ravel()
    res = simulate(sys, 0.3, dt=5e-3, method="cvodes", rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(res["w"] - ref)) <= 1e-8 * np.max(np.abs(ref))
    phi_ref = control.step_response(12.0 * w_tf * control.tf([1], [1, 0]), t).outputs.ravel()
    assert np.max(np.abs(res["phi"] - phi_ref)) <= 1e-8 * np.max(np.abs(phi_ref))


def test_steady_speed_balances_motor_torque_against_the_stribeck_friction():
    sys = dc_motor()
    p = {n: sys.parameter(n).value for n in sys.parameter_names}
    R, k, b, N = p["motor_R"], p["motor_k"], p["motor_b"], p["gear_ratio"]
    F = [p[f"friction_{n}"] for n in ("F_C", "F_S", "v_S", "delta", "F_v")]

    def balance(wL):  # motor torque = bearing + friction reflected through the gear
        i = (12.0 - k * N * wL) / R
        return k * i - b * N * wL - float(stribeck(wL, *F)) / N

    w_ss = brentq(balance, 1e-3, 12.0 / (k * N))
    res = simulate(sys, 1.5, dt=1e-3)
    assert res["w"][-1] == pytest.approx(w_ss, rel=1e-6)
    assert res["i"][-1] == pytest.approx((12.0 - k * N * w_ss) / R, rel=1e-5)


def test_a_derivative_can_be_an_output():
    from mbd.models import flatten
    from mbd.models.dc_motor import DCMotorDrive

    sys = flatten(DCMotorDrive(), outputs=["der(load.w)"])
    res = simulate(sys, 0.2, dt=1e-4)
    fd = np.gradient(res["w"], res.t)  # second order in the interior
    acc = res["der_load_w"]
    assert np.allclose(acc[10:-10], fd[10:-10], rtol=1e-3, atol=1e-2 * np.max(np.abs(acc)))


def test_speed_loop_tracks_and_its_anti_windup_holds_the_saturated_equilibrium():
    from mbd.models import flatten
    from mbd.models.dc_motor import DCMotorSpeedLoop

    sys = load("dc_motor_speed_pi")
    assert sys.discrete.Ts == 1e-3 and sys.discrete.input_names == ("w_ref", "plant_w")
    res = simulate(sys, 1.0)
    assert res["w"][-1] == pytest.approx(20.0, abs=1e-4)  # integral action: no offset
    assert np.all(np.abs(res["pi_u"]) <= 24.0)
    # an unreachable reference saturates the command; back-calculation then holds
    # k/Ti e = (v - u_max)/Tt, i.e. v = u_max + Tt k e / Ti (no wind-up)
    sat = flatten(DCMotorSpeedLoop(), outputs=["pi.v"])
    res = simulate(sat, 1.5, inputs={"w_ref": 100.0})
    e = 100.0 - res["w"][-1]
    assert res["pi_u"][-1] == 24.0
    assert res["pi_v"][-1] == pytest.approx(24.0 + 0.02 * 0.8 * e / 0.05, rel=1e-6)
