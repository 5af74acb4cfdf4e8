"""Single-track model: linearisation, steady-state cornering, magic-formula tyre."""

import numpy as np
import pytest

from mbd.models.vehicles.car import CAR_DATA, car
from mbd.models.vehicles.single_track import (
    UnknownTyreModel,
    single_track_matrices,
    understeer_gradient,
    yaw_rate_gain,
)
from mbd.models.vehicles.tyres import magic_formula, pacejka_lateral_force
from mbd.simulation import simulate

D = CAR_DATA
L = D["l_f"] + D["l_r"]


def test_understeer_gradient_by_hand():
    # 1573 kg (1.58 - 1.1) m / (160 kN/rad 2.68 m)
    assert understeer_gradient(D["m"], D["c_f"], D["c_r"], D["l_f"], D["l_r"]) == pytest.approx(
        1573 * 0.48 / (160e3 * 2.68), rel=1e-14
    )


@pytest.mark.parametrize("m,v", [(1450.0, 5.0), (1573.0, 20.0), (1900.0, 40.0)])
def test_linearisation_equals_matrices(m, v):
    lin = car(speed=v).linearize(params={"m": m})
    A, B = single_track_matrices(m, v, D["J"], D["c_f"], D["c_r"], D["l_f"], D["l_r"])
    np.testing.assert_allclose(lin.A[:2, :2], A, rtol=1e-13)
    np.testing.assert_allclose(lin.B[:2, :1], B, rtol=1e-13)


@pytest.mark.parametrize("v", [8.0, 25.0])
def test_steady_state_cornering_equals_analytic_formulas(v):
    """Simulate a constant steering angle to steady state (independent of the matrices)."""
    delta = 0.01
    res = simulate(car(speed=v), 4.0, dt=2e-3, inputs={"delta": delta})
    r_ss, a_y = res["yaw_rate"][-1], res["a_y"][-1]
    assert r_ss / delta == pytest.approx(
        yaw_rate_gain(D["m"], v, D["c_f"], D["c_r"], D["l_f"], D["l_r"]), rel=1e-8
    )
    # delta = l/R + EG a_y with 1/R = r/v
    eg = (delta - L * r_ss / v) / a_y
    assert eg == pytest.approx(
        understeer_gradient(D["m"], D["c_f"], D["c_r"], D["l_f"], D["l_r"]), rel=1e-6
    )
    assert a_y == pytest.approx(v * r_ss, rel=1e-9)  # steady state: beta' = 0


def test_oversteer_car_has_critical_speed():
    # a stiff front axle makes it oversteer: EG < 0, gain blows up at v_crit = sqrt(-l/EG)
    eg = understeer_gradient(1500.0, 120e3, 60e3, 1.5, 1.0)
    assert eg < 0
    v_crit = np.sqrt(-2.5 / eg)
    A, _ = single_track_matrices(1500.0, v_crit, 2500.0, 120e3, 60e3, 1.5, 1.0)
    assert np.linalg.det(A) == pytest.approx(0.0, abs=1e-9)


def test_pacejka_shares_the_linearisation():
    lin = car(tyre="linear").linearize()
    nl = car(tyre="pacejka").linearize()
    np.testing.assert_allclose(nl.A, lin.A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(nl.B, lin.B, rtol=1e-12, atol=1e-12)


def test_magic_formula_slope_and_peak():
    c, fz = 160e3, 9000.0
    h = 1e-7
    slope = (float(pacejka_lateral_force(h, c, fz)) - float(pacejka_lateral_force(-h, c, fz))) / (
        2 * h
    )
    assert slope == pytest.approx(c, rel=1e-6)
    alphas = np.linspace(0, 0.5, 20001)
    peak = max(float(pacejka_lateral_force(a, c, fz, mu=0.8)) for a in alphas[::20])
    assert peak == pytest.approx(0.8 * fz, rel=1e-4)
    # with E = 0 and C = 1 the formula is D sin(atan(B x)) = D B x / sqrt(1 + (B x)^2)
    x = 0.37
    assert float(magic_formula(x, 3.0, 1.0, 2.0, 0.0)) == pytest.approx(
        2.0 * 3 * x / np.sqrt(1 + (3 * x) ** 2), rel=1e-14
    )


def test_pacejka_saturates_in_hard_cornering():
    lin = simulate(car(tyre="linear"), 3.0, dt=2e-3, inputs={"delta": 0.1})
    nl = simulate(car(tyre="pacejka"), 3.0, dt=2e-3, inputs={"delta": 0.1})
    fz_f = D["m"] * 9.81 * D["l_r"] / L
    assert np.max(np.abs(nl["F_yf"])) <= fz_f * (1 + 1e-9)
    assert abs(nl["a_y"][-1]) < 9.81 * 1.0001  # friction circle: |a_y| <= mu g
    assert abs(lin["a_y"][-1]) > 9.81  # the linear tyre does not know friction


def test_unknown_tyre_names_the_options():
    with pytest.raises(UnknownTyreModel, match="'brush'.*linear, pacejka"):
        car(tyre="brush")


def test_standstill_is_rejected_with_the_reason():
    from mbd.system import ModelError

    with pytest.raises(ModelError, match="'car': speed must be > 0"):
        car(speed=0.0)
