"""Library examples: characteristic polynomials against second implementations, verdicts
against eigenvalues on dense grids."""

import numpy as np
import pytest
import sympy as sp

from mbd.analysis.box import ParameterBox
from mbd.analysis.gamma import analyse
from mbd.analysis.polynomial import from_expression, from_system
from mbd.analysis.regions import gamma_region
from mbd.models.gamma_examples import ackermann_bus_guidance, gamma_seed, joint_servo_pid


def _ratio_constant(a, b):
    ratio = a / b
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)


def test_seed_system_gives_the_seed_polynomial():
    p = from_system(gamma_seed(), ["q1"])
    ref = from_expression("(39 + 2*q1)*s^3 + 54*s^2 + (14.5 + q1)*s + 1", ["q1"])
    for q in (0.0, 0.3, 1.0):
        _ratio_constant(p.coefficients(np.array([[q]]))[0], ref.coefficients(np.array([[q]]))[0])


def test_bus_polynomial_matches_the_vehicle_module():
    from mbd.models.vehicles.bus import ackermann_bus_characteristic_polynomial

    s, m, v = sp.symbols("s m v")
    ref = sp.Poly(sp.together(ackermann_bus_characteristic_polynomial(s, m, v)), s)
    p = from_system(ackermann_bus_guidance(), ["m", "v"])
    for mv, vv in [(9950.0, 1.0), (20000.0, 7.5), (32000.0, 20.0)]:
        want = np.array(
            [float(sp.together(c).subs({m: mv, v: vv})) for c in ref.all_coeffs()[::-1]]
        )
        _ratio_constant(p.coefficients(np.array([[mv, vv]]))[0], want)


def _grid_eig_margin(system, region, box, n):
    worst = np.inf
    for q in np.stack(np.meshgrid(*box.axes(n)), -1).reshape(-1, box.dim):
        A = system.with_parameters(**box.point(q)).linearize().A
        worst = min(worst, region.margin(np.linalg.eigvals(A)).min())
    return worst


def test_joint_servo_is_robustly_gamma_stable_with_exact_margin():
    sys_ = joint_servo_pid()
    box = ParameterBox.from_system(sys_)
    region = gamma_region(**sys_.metadata["gamma_region"])
    r = analyse(from_system(sys_, box.names), region, box)
    assert r.stable is True and r.method == "boundary" and 1 < r.margin < 3
    assert r.margin_upper / r.margin - 1 <= 1e-6
    assert _grid_eig_margin(sys_, region, box, 6) > 0  # independent: eigenvalues of A
    # the witness (on the box scaled by margin_upper) is just outside the region: the
    # eigenvalues of the linearised model put a pole beyond the boundary, by a hair
    A = sys_.with_parameters(**r.witness).linearize().A
    eig = np.linalg.eigvals(A)
    m = region.margin(eig)
    assert m.min() < 0 and abs(m.min()) < 1e-8 * abs(eig).max()


@pytest.mark.slow
def test_bus_under_lateral_guidance_is_robustly_gamma_stable():
    sys_ = ackermann_bus_guidance()
    box = ParameterBox.from_system(sys_)
    region = gamma_region(**sys_.metadata["gamma_region"])
    r = analyse(from_system(sys_, box.names), region, box)
    assert r.stable is True and r.margin > 1
    assert _grid_eig_margin(sys_, region, box, 9) > 0
    # a stricter decay requirement fails on the box
    strict = gamma_region(sigma=0.2, zeta=0.1)
    assert not analyse(from_system(sys_, box.names), strict, box, method="grid").stable
    assert _grid_eig_margin(sys_, strict, box, 9) < 0
