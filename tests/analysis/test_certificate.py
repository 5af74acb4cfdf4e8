"""Bernstein forms, the certified zero exclusion and the hyperbola's root-free test.

References: direct evaluation of the polynomials on dense grids and numpy.roots; nothing
here is checked against the code under test.
"""

import numpy as np
import pytest

from mbd.analysis.bernstein import bernstein_from_monomial, bernstein_from_values, split_half
from mbd.analysis.box import ParameterBox
from mbd.analysis.certificate import BernsteinFamily, exclude_zero
from mbd.analysis.polynomial import from_expression
from mbd.analysis.regions import Disc, HalfPlane, Hurwitz, Hyperbola, Sector, UnitDisc
from mbd.analysis.witness import certified_witness


def _bernstein_eval(b, t):
    from math import comb

    d = len(b) - 1
    return sum(b[j] * comb(d, j) * t**j * (1 - t) ** (d - j) for j in range(d + 1))


def test_monomial_conversion_and_halving_reproduce_the_polynomial():
    rng = np.random.default_rng(3)
    m = rng.normal(size=7)
    b = bernstein_from_monomial(m)
    t = np.linspace(0, 1, 101)
    np.testing.assert_allclose(_bernstein_eval(b, t), np.polyval(m[::-1], t), atol=1e-12)
    low, up = split_half(b, 0)
    np.testing.assert_allclose(_bernstein_eval(low, t), np.polyval(m[::-1], t / 2), atol=1e-12)
    np.testing.assert_allclose(_bernstein_eval(up, t), np.polyval(m[::-1], 0.5 + t / 2), atol=1e-12)


def test_range_enclosure_of_a_two_variable_polynomial():
    # f(x, y) = x^2 y - 3 x y^2 + y on the unit box, degrees (2, 2)
    def f(x, y):
        return x**2 * y - 3 * x * y**2 + y

    g = np.arange(3) / 2
    vals = f(g[:, None], g[None, :])
    b = bernstein_from_values(vals, (2, 2))
    x, y = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, 1, 201))
    dense = f(x, y)
    assert b.min() <= dense.min() + 1e-12 and dense.max() <= b.max() + 1e-12
    # vertices are interpolated exactly
    for i, j in [(0, 0), (0, 2), (2, 0), (2, 2)]:
        assert abs(b[i, j] - vals[i, j]) < 1e-12


# the worked example of docs/THEORY.md §13.8 (the catalog's gamma_seed)
WORKED_EXAMPLE = "(39 + 2*q1)*s^3 + 54*s^2 + (14.5 + q1)*s + 1"
K_EXAMPLE = (0.5 + 744 / 52) / 0.5  # a2 a1 = a3 a0 at q1 = -744/52 (Hurwitz condition, cubic)


@pytest.mark.parametrize(
    "k, status",
    [(1.0, "proved"), (K_EXAMPLE * (1 - 1e-6), "proved"), (K_EXAMPLE * 1.001, "witness")],
)
def test_zero_exclusion_on_the_seed_family(k, status):
    p = from_expression(WORKED_EXAMPLE, ["q1"])
    box = ParameterBox.parse(["q1=0:1"]).scaled(k)
    res = exclude_zero(BernsteinFamily(p), Hurwitz(), box.lo, box.hi, budget=20000)
    assert res.status == status
    if status == "witness":
        q = res.witness.q[0]
        assert box.lo[0] <= q <= box.hi[0]
        # independent: the cubic Hurwitz condition fails there, and numpy.roots agrees
        a3, a2, a1, a0 = 39 + 2 * q, 54, 14.5 + q, 1
        assert a2 * a1 <= a3 * a0
        assert np.roots([a3, a2, a1, a0]).real.max() > 0


def test_witnesses_are_certified_roots_outside():
    # s^2 + q s + 1: roots -q/2 +- j sqrt(1 - q^2/4), right of the axis by -q/2
    p = from_expression("s^2 + q*s + 1", ["q"])
    w = certified_witness(p, Hurwitz(), np.array([-0.1]))
    assert w is not None and w.kind == "root" and abs(w.root.real - 0.05) < 1e-15
    assert certified_witness(p, Hurwitz(), np.array([0.1])) is None
    # on the boundary (roots +-j exactly) is not a witness: no disc around j is outside
    assert certified_witness(p, Hurwitz(), np.array([0.0])) is None
    # 5e-14 outside: far below what numpy.roots could be trusted with, proved all the same
    w = certified_witness(p, Hurwitz(), np.array([-1e-13]))
    assert w is not None and w.radius < 1e-40 and w.root.real > w.radius
    # q s^2 + s + 1 at q = 0: the degree drops, a root at infinity
    p = from_expression("q*s^2 + s + 1", ["q"])
    assert certified_witness(p, Hurwitz(), np.array([0.0])).kind == "degree drop"


FACTORED = "(s + 1 + q1)*(s^2 + (1.4 + q2)*s + 1 + q3)"


@pytest.mark.parametrize(
    "region, k_star",
    [
        # roots -1 - q1 and of s^2 + b s + c, b = 1.4 + q2, c = 1 + q3; box half widths 0.1
        (Hurwitz(), 10.0),  # q1 > -1, c > 0
        # shifted quadratic w^2 + (b - 2 sigma) w + (c - sigma b + sigma^2) Hurwitz:
        # 0.76 + q3 - 0.2 q2 > 0 at (q2, q3) = (0.1 k, -0.1 k): k = 0.76 / 0.12
        (HalfPlane(0.2), 0.76 / 0.12),
        # damping b / (2 sqrt(c)) > 0.4: (1.4 - x)^2 = 0.64 (1 + x), x = 0.1 k = 0.44
        (Sector(0.4), 4.4),
        # Jury for z^2 + (b/3) z + c/9: b < 3 + c/3 at (q2, q3) = (0.1 k, -0.1 k): k = 14.5
        (Disc(3.0), 14.5),
    ],
)
def test_zero_exclusion_on_a_factored_multilinear_family(region, k_star):
    p = from_expression(FACTORED, ["q1", "q2", "q3"])
    box = ParameterBox.parse(["q1=-0.1:0.1", "q2=-0.1:0.1", "q3=-0.1:0.1"])
    fam = BernsteinFamily(p)
    b = box.scaled(k_star * (1 - 1e-3))
    assert exclude_zero(fam, region, b.lo, b.hi, budget=50000).status == "proved"
    b = box.scaled(k_star * 1.01)
    res = exclude_zero(fam, region, b.lo, b.hi, budget=50000)
    assert res.status == "witness"
    assert np.all(res.witness.q >= b.lo) and np.all(res.witness.q <= b.hi)
    roots = np.roots(p.coefficients(res.witness.q[None])[0][::-1])
    assert region.margin(roots).min() < 0


def test_hyperbola_sturm_test_matches_numpy_roots():
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 4, 5, 6, 8):
        for sigma, zeta in [(0.5, 0.5), (0.1, 0.3), (1.0, 0.7), (0.2, 0.9)]:
            h = Hyperbola(sigma, zeta)
            rows = []
            for _ in range(600):
                roots = []
                for _ in range(n // 2):
                    z = complex(-rng.uniform(0, 3), rng.uniform(0, 3))
                    roots += [z, z.conjugate()]
                if n % 2:
                    roots.append(-rng.uniform(0, 3))
                rows.append(np.poly(roots).real[::-1] * rng.choice([-1.0, 1.0]))
            a = np.array(rows)
            fast = h.stable(a)
            margins = np.array([h.margin(np.roots(r[::-1])).min() for r in a])
            clear = np.abs(margins) > 1e-8
            np.testing.assert_array_equal(fast[clear], margins[clear] > 0)
            assert 0 < fast.mean() < 1 or n > 6


def test_unit_disc_zero_exclusion_for_a_discrete_family():
    # z^2 - q1 z + q2: Schur stable iff |q2| < 1 and |q1| < 1 + q2 (Jury's conditions)
    p = from_expression("s^2 - q1*s + q2", ["q1", "q2"], discrete=True)
    box = ParameterBox.parse(["q1=-0.5:0.5", "q2=0:0.4"])
    fam = BernsteinFamily(p)
    # k* from Jury: |q2| < 1 gives (1 - 0.2) / 0.2 = 4; |q1| < 1 + q2 on the vertex
    # (q1, q2) = (0.5 k, 0.2 - 0.2 k): 0.5 k = 1.2 - 0.2 k -> k = 12/7
    k_star = 12 / 7
    b = box.scaled(k_star * (1 - 1e-4))
    assert exclude_zero(fam, UnitDisc(), b.lo, b.hi).status == "proved"
    b = box.scaled(k_star * 1.01)
    res = exclude_zero(fam, UnitDisc(), b.lo, b.hi)
    assert res.status == "witness"
    q1, q2 = res.witness.q
    assert np.abs(np.roots([1, -q1, q2])).max() > 1
