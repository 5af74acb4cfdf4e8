"""The issue's must-holds: the worked example (THEORY.md §13.8), textbook failures, bad input.

References are independent of the Routh/Hurwitz machinery: analytic Hurwitz conditions
and numpy.roots on dense grids.
"""

from fractions import Fraction

import numpy as np
import pytest
from scipy.optimize import brentq

from mbd.analysis.boundary import stability_intervals
from mbd.analysis.box import BoxError, ParameterBox
from mbd.analysis.gamma import UNKNOWN, analyse
from mbd.analysis.polynomial import NotAPolynomial, UnknownSymbol, from_expression
from mbd.analysis.regions import Disc, Hurwitz, RegionError, Sector, gamma_region
from mbd.analysis.witness import certified_witness, exact_degree_drops

# the worked example of docs/THEORY.md §13.8
WORKED_EXAMPLE = "(39 + 2*q1)*s^3 + 54*s^2 + (14.5 + q1)*s + 1"


def example_coeffs(q):
    return [39 + 2 * q, 54.0, 14.5 + q, 1.0]  # descending, for numpy.roots


def max_real(q):
    return np.roots(example_coeffs(q)).real.max()


@pytest.mark.parametrize("method", ["auto", "grid", "boundary", "kharitonov"])
def test_seed_is_robustly_stable_on_the_unit_interval(method):
    p = from_expression(WORKED_EXAMPLE, ["q1"])
    r = analyse(p, Hurwitz(), ParameterBox.parse(["q1=0:1"]), method=method)
    assert r.stable is True
    assert r.margin > 1
    # independent: numpy.roots on a dense grid of the box
    assert max(max_real(q) for q in np.linspace(0, 1, 501)) < 0


def test_seed_stability_interval_and_boundary_against_roots():
    p = from_expression(WORKED_EXAMPLE, ["q1"])
    intervals, crossings = stability_intervals(p, Hurwitz(), -30.0, 30.0)
    assert len(intervals) == 1
    lo, hi = intervals[0]
    # independent reference: bisection on the largest real part from numpy.roots
    ref = brentq(max_real, -14.5, -14.0, xtol=1e-13)
    assert abs(lo - ref) < 1e-6
    assert abs(lo - (-744 / 52)) < 1e-9  # a2 a1 = a3 a0  <=>  52 q1 = -744
    assert hi == 30.0
    kinds = {c.kind: c for c in crossings}
    assert abs(kinds["infinite"].q[0] + 19.5) < 1e-9  # a3 = 39 + 2 q1 = 0
    crit = kinds["complex"]
    omega = np.roots(example_coeffs(crit.q[0])).imag.max()
    assert abs(crit.frequency - omega) < 1e-6
    assert abs(crit.frequency - np.sqrt((14.5 + ref) / (39 + 2 * ref))) < 1e-6
    # k*: the box [0, 1] scaled about 0.5 first touches the crossing at -744/52
    r = analyse(p, Hurwitz(), ParameterBox.parse(["q1=0:1"]))
    k_star = (0.5 + 744 / 52) / 0.5
    assert r.margin <= k_star <= r.margin_upper and r.margin_upper / r.margin - 1 <= 1e-6
    assert abs(r.witness["q1"] - ref) < 1e-6 and max_real(r.witness["q1"]) > 0
    assert abs(r.critical_frequency - omega) < 1e-6


def test_textbook_1_seed_on_a_wider_box_is_caught():
    p = from_expression(WORKED_EXAMPLE, ["q1"])
    box = ParameterBox.parse(["q1=-15:1"])
    for method in ("auto", "grid", "kharitonov"):
        r = analyse(p, Hurwitz(), box, method=method)
        assert r.stable is False
        k_star = (744 / 52 - 7) / 8  # centre -7, half width 8
        assert r.margin <= k_star <= r.margin_upper <= k_star * (1 + 1e-6)
        assert max_real(r.worst["q1"]) > 0 and max_real(r.witness["q1"]) > 0


def test_textbook_2_interval_polynomial_kharitonov_polynomial_unstable():
    # s^3 + a2 s^2 + a1 s + a0 with independent intervals; Hurwitz iff a2 a1 > a0
    p = from_expression("s^3 + a2*s^2 + a1*s + a0", ["a0", "a1", "a2"])
    box = ParameterBox.parse(["a0=1:3", "a1=1:2", "a2=1:2"])
    r = analyse(p, Hurwitz(), box, method="kharitonov")
    assert r.stable is False and r.method == "kharitonov"
    assert np.roots([1, 1, 1, 3]).real.max() > 0  # the vertex (a0, a1, a2) = (3, 1, 1)
    stable_box = ParameterBox.parse(["a0=1:2", "a1=1.5:2", "a2=1.5:2"])
    assert analyse(p, Hurwitz(), stable_box, method="kharitonov").stable is True
    assert analyse(p, Hurwitz(), stable_box, method="grid").stable is True


INTERIOR = "s^3 + (1 + q1^2 + q2^2)*s^2 + (0.3 + q1^2 + q2^2)*s + 1"


def test_textbook_3_stable_on_every_vertex_and_edge_but_not_inside():
    p = from_expression(INTERIOR, ["q1", "q2"])
    box = ParameterBox.parse(["q1=-1:1", "q2=-1:1"])
    # independent: every point of every edge is stable (numpy.roots), the centre is not
    t = np.linspace(-1, 1, 201)
    for q1, q2 in [
        (t, -np.ones_like(t)),
        (t, np.ones_like(t)),
        (-np.ones_like(t), t),
        (np.ones_like(t), t),
    ]:
        a = p.coefficients(np.stack([q1, q2], 1))
        assert all(np.roots(row[::-1]).real.max() < 0 for row in a)
    assert np.roots(p.at({"q1": 0, "q2": 0})[::-1]).real.max() > 0
    for method in ("kharitonov", "auto", "grid"):
        r = analyse(p, Hurwitz(), box, method=method)
        assert r.stable is False
        assert r.margin == r.margin_upper == 0.0  # the centre itself is unstable
        assert r.witness == {"q1": 0.0, "q2": 0.0}
    r = analyse(p, Hurwitz(), box, method="kharitonov")
    assert any("not sufficient" in n for n in r.notes)
    # the exact boundary is the circle q1^2 + q2^2 = r0 with (1 + r0)(0.3 + r0) = 1
    r0 = (-1.3 + np.sqrt(1.3**2 + 4 * 0.7)) / 2
    pts = np.concatenate([c.points for c in r.boundary.curves])
    pts = pts[np.isfinite(pts).all(1)]
    assert len(pts) > 100
    np.testing.assert_allclose((pts**2).sum(1), r0, atol=1e-9)


def test_textbook_4_hurwitz_stable_but_not_damped_enough():
    p = from_expression("s^2 + q*s + 1", ["q"])
    box = ParameterBox.parse(["q=0.5:2"])
    assert analyse(p, Hurwitz(), box).stable is True
    r = analyse(p, Sector(0.5), box)
    assert r.stable is False
    assert abs(r.critical["q"] - 1.0) < 1e-8  # damping of s^2 + q s + 1 is q / 2
    assert r.witness["q"] < 1.0  # less damped than 0.5: a true witness
    k_star = (1.25 - 1.0) / 0.75
    assert r.margin <= k_star <= r.margin_upper <= k_star * (1 + 1e-6)


def test_bad_input_gives_errors_never_verdicts():
    with pytest.raises(NotAPolynomial, match="not a polynomial in s"):
        from_expression("1/(s + q1)", ["q1"])
    with pytest.raises(UnknownSymbol, match="'k'"):
        from_expression("s^2 + k*s + q1", ["q1"])
    with pytest.raises(BoxError, match="inverted"):
        ParameterBox.parse(["q1=1:0"])
    with pytest.raises(BoxError, match="empty"):
        ParameterBox.parse(["q1=1:1"])
    with pytest.raises(BoxError, match="NAME=LO:HI"):
        ParameterBox.parse(["q1=1"])
    with pytest.raises(BoxError, match="at least one"):
        ParameterBox.parse([])
    p = from_expression(WORKED_EXAMPLE, ["q1"])
    with pytest.raises(RegionError, match="left half plane"):
        gamma_region(sigma=-0.5)
    with pytest.raises(RegionError, match="right half plane"):
        analyse(p, Disc(2.0), ParameterBox.parse(["q1=0:1"]))
    with pytest.raises(UnknownSymbol, match="q9"):
        analyse(p, Hurwitz(), ParameterBox.parse(["q1=0:1", "q9=0:1"]))


def test_a_vanishing_leading_coefficient_is_a_verdict_with_its_witness():
    # (39 + 2 q1) s^3 + 54 s^2 + (14.5 + q1) s + 1 on q1 in [-20, 1]: a3 vanishes at
    # q1 = -19.5, but Routh's a2 a1 > a3 a0 already fails at q1 = -744/52, k = 0.458
    p = from_expression(WORKED_EXAMPLE, ["q1"])
    r = analyse(p, Hurwitz(), ParameterBox.parse(["q1=-20:1"]))
    assert r.stable is False
    k_routh = (-9.5 + 744 / 52) / 10.5
    assert r.margin <= k_routh <= r.margin_upper <= k_routh * (1 + 1e-6)
    assert any("vanishes at or near q1 = -19.5" in n for n in r.notes)
    # q1 q2 s^2 + s + 1: the degree drops at the centre (q1 = 0), a root at infinity; for
    # q1 < 0 the product of the roots 1 / (q1 q2) is negative, a root in the right half plane
    p2 = from_expression("q1*q2*s^2 + s + 1", ["q1", "q2"])
    r = analyse(p2, Hurwitz(), ParameterBox.parse(["q1=-1:1", "q2=1:2"]))
    assert r.stable is False and r.margin == 0 and r.margin_upper == 0
    assert r.witness_kind == "degree drop" and r.witness_root is None
    assert r.witness["q1"] * r.witness["q2"] == 0
    assert r.to_json()["witness_kind"] == "degree drop"


def test_a_leading_coefficient_that_only_touches_zero_is_a_degree_drop():
    # (q - 1/4)^2 s^2 + s + 1 on q in [0, 0.9]: for q != 1/4 all coefficients are positive,
    # so the quadratic is Hurwitz (analytic) and no root is ever outside; a2 touches 0 at
    # q = 1/4 only, off every grid point and with no sign change, and there the degree
    # drops. k* is the scaling that first reaches it, |1/4 - 0.45| / 0.45 = 4/9.
    p = from_expression("(q - 1/4)^2*s^2 + s + 1", ["q"])
    r = analyse(p, Hurwitz(), ParameterBox.parse(["q=0:0.9"]))
    assert r.stable is False
    assert r.witness_kind == "degree drop" and r.witness == {"q": 0.25}
    assert r.margin <= 4 / 9 <= r.margin_upper and r.margin_upper / r.margin - 1 <= 1e-6
    near = np.linspace(0.25 - 1e-3, 0.25 + 1e-3, 201)
    assert max(np.roots([(q - 0.25) ** 2, 1, 1]).real.max() for q in near if q != 0.25) < 0
    # the same zero at q = 3/10, which no float holds: no witness can be named and no
    # proof exists, so the verdict is unknown, never stable, and the note says where
    p = from_expression("(q - 3/10)^2*s^2 + s + 1", ["q"])
    r = analyse(p, Hurwitz(), ParameterBox.parse(["q=0:0.9"]), budget=20_000)
    assert r.stable is UNKNOWN and r.margin < 1 / 3 and r.witness is None
    assert any("vanishes exactly at q = 3/10" in n for n in r.notes)


def test_exact_degree_drops_on_the_lines_through_the_centre():
    # a3 = (q1 - 1/4)^2 (q2 + 1) (q2 - 5/8): zeros q1 = 1/4 (touching) and q2 = 5/8 on the
    # lines through the centre (0.5, 0.5) of [0, 1]^2; q2 = -1 is outside the box
    p = from_expression("(q1 - 1/4)^2*(q2 + 1)*(q2 - 5/8)*s^3 + s^2 + s + 1", ["q1", "q2"])
    points, unnamed = exact_degree_drops(p, [0.0, 0.0], [1.0, 1.0])
    assert sorted(map(tuple, points)) == [(0.25, 0.5), (0.5, 0.625)]
    assert unnamed == []
    for q in points:
        assert certified_witness(p, Hurwitz(), q).kind == "degree drop"
    points, unnamed = exact_degree_drops(
        from_expression("(3*q1 - 1)*s^2 + s + 1", ["q1"]), [0.0], [1.0]
    )
    assert points == [] and unnamed == [{0: Fraction(1, 3)}]
