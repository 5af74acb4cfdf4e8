"""DC-motor drive and three-loop cascade: friction law, energy balance, limits, discretisation."""

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from mbd.models.library.friction import stribeck
from mbd.models.robots.servo import (
    CascadeGains,
    DCDrive,
    drive_plant,
    friction_torque,
    servo_loop,
)
from mbd.simulation import simulate

DRIVE = DCDrive()
GAINS = CascadeGains(K_pp=15.0, K_pv=200.0, K_iv=9000.0, K_pi=0.7, K_ii=360.0)
NO_COULOMB = {"F_c_j": 0.0, "F_s_j": 0.0}


def test_friction_is_stribeck_away_from_zero_and_odd():
    d = {k: getattr(DRIVE, k) for k in ("F_c", "F_s", "v_s", "F_v", "v_smooth")}
    v = np.array([0.1, 0.15, 0.3, 2.0])  # >= 10 v_smooth: tanh = 1
    want = DRIVE.F_c + (DRIVE.F_s - DRIVE.F_c) * np.exp(-((v / DRIVE.v_s) ** 2)) + DRIVE.F_v * v
    got = np.array([float(friction_torque(x, d)) for x in v])
    np.testing.assert_allclose(got, want, rtol=1e-6)
    assert [float(friction_torque(-x, d)) for x in v] == pytest.approx(-got)
    assert float(friction_torque(0.0, d)) == 0.0


def test_friction_expression_is_the_library_stribeck_curve_with_a_tanh_sign():
    """The servo has no Stribeck formula of its own: its SX expression, evaluated, is
    the library curve (exponent 2, sign tanh(q'/v_smooth)) to rounding."""
    d = {k: getattr(DRIVE, k) for k in ("F_c", "F_s", "v_s", "F_v", "v_smooth")}
    qd = ca.SX.sym("qd")
    f = ca.Function("tau_f", [qd], [friction_torque(qd, d)])
    v = np.concatenate([-np.logspace(-4, 1, 30), [0.0], np.logspace(-4, 1, 30)])
    want = stribeck(v, d["F_c"], d["F_s"], d["v_s"], 2.0, d["F_v"], sign=np.tanh(v / d["v_smooth"]))
    got = np.array([float(f(x)) for x in v])
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)


def test_parameters_carry_units_and_friction_ranges():
    params = {p.name: p for p in DRIVE.parameters("q2")}
    assert params["R_q2"].unit == "ohm" and not params["R_q2"].uncertain
    fc = params["F_c_q2"]
    assert (fc.min, fc.max) == pytest.approx((0.7 * DRIVE.F_c, 1.3 * DRIVE.F_c))
    assert {p.name for p in GAINS.parameters("q2")} >= {"K_pp_q2", "K_iv_q2", "K_ii_q2"}
    quill = {p.name: p.unit for p in DCDrive(prismatic=True).parameters("q3")}
    assert (quill["F_c_q3"], quill["F_v_q3"], quill["N_q3"]) == ("N", "N.s/m", "rad/m")


def test_drive_energy_balance_open_loop():
    """Electrical energy in = copper loss + magnetic + kinetic energy + friction losses."""
    plant = drive_plant(DRIVE, J_load=0.8, b_load=0.2)
    res = simulate(plant, 0.6, dt=2e-4, inputs={"u": lambda t: 24.0 * (t > 0.01)})
    t, qd, i, u = res.t, res["qd"], res["i"], res["u"]
    d = {k: getattr(DRIVE, k) for k in ("F_c", "F_s", "v_s", "F_v", "v_smooth")}
    tau_f = np.array([float(friction_torque(v, d)) for v in qd])
    J = 0.8 + DRIVE.reflected_inertia
    b = 0.2 + DRIVE.N**2 * DRIVE.b_m
    e_in = cumulative_trapezoid(u * i, t, initial=0)
    e_out = (
        cumulative_trapezoid(DRIVE.R * i**2 + b * qd**2 + tau_f * qd, t, initial=0)
        + 0.5 * DRIVE.L * i**2
        + 0.5 * J * qd**2
    )
    assert qd[-1] > 1.0  # it really runs
    assert np.max(np.abs(e_in - e_out)) < 1e-3 * e_in[-1]
    # steady speed of the loaded motor: N k_t i = b qd + tau_f, u = R i + k_e N qd
    res = simulate(plant, 0.5, dt=1e-3, inputs={"u": 24.0}, params=NO_COULOMB)
    b_tot = b + DRIVE.F_v
    k = DRIVE.N * DRIVE.k_t
    qd_ss = 24.0 * k / (DRIVE.R * b_tot + k * DRIVE.k_e * DRIVE.N)
    assert res["qd"][-1] == pytest.approx(qd_ss, rel=1e-6)


def test_large_step_respects_limits_and_settles_without_windup():
    loop = servo_loop(DRIVE, 1.0, GAINS, Ts=1e-3)
    res = simulate(loop, 3.0, inputs={"q_ref": 2.0})
    assert np.max(np.abs(res["u"])) <= DRIVE.u_max
    assert np.max(np.abs(res["i"])) <= 1.05 * DRIVE.i_max  # current tracks its clamped ref
    assert np.max(np.abs(res["i"])) > 0.9 * DRIVE.i_max  # the limit was active
    assert np.max(res["q"]) < 2.0 * 1.1  # anti-windup keeps the overshoot small
    assert res["q"][-1] == pytest.approx(2.0, abs=1e-4)


def test_discrete_cascade_converges_to_the_continuous_one():
    cont = servo_loop(DRIVE, 1.0, GAINS)
    r_c = simulate(cont, 0.25, dt=1e-4, inputs={"q_ref": 0.01}, params=NO_COULOMB)
    diffs = []
    for Ts in (1e-3, 2e-4):
        disc = servo_loop(DRIVE, 1.0, GAINS, Ts=Ts)
        r_d = simulate(disc, 0.25, dt=1e-4, inputs={"q_ref": 0.01}, params=NO_COULOMB)
        diffs.append(np.max(np.abs(r_d["q"] - r_c["q"])))
    assert diffs[0] < 0.05 * 0.01
    assert diffs[1] < diffs[0] / 2  # first-order convergence in Ts


@pytest.mark.parametrize("k_ip", [0.0, 100.0])
def test_constant_torque_disturbance_is_rejected(k_ip):
    """A wrong constant feed-forward acts as a load torque; the integrators remove it."""
    gains = replace(GAINS, K_ip=k_ip)
    loop = servo_loop(DRIVE, 1.0, gains, position_integral=k_ip > 0)
    assert len(loop.states) == (6 if k_ip else 5)
    load = {"q_ref": 0.1, "tau_ff": lambda t: -20.0 * (t >= 1.0)}
    res = simulate(loop, 2.5, dt=5e-4, inputs=load)
    assert np.max(np.abs(res["q"] - 0.1)[res.t > 1.0]) > 1e-3  # it was disturbed
    assert res["q"][-1] == pytest.approx(0.1, abs=1e-6)
