"""Exact arithmetic of the certificates: region tests, inner rational regions, outward
rounding and interval enclosures.

References: roots placed by hand (every test polynomial is built from its roots, so where
they lie is known without solving anything), Python's ``math`` module and ``fractions``
for values, ``mpmath`` at 50 digits for angles; nothing here is computed by the code
under test.
"""

import math
from fractions import Fraction

import mpmath
import numpy as np
import pytest
import sympy as sp

from mbd.analysis.exact import ExactFamily, outward_box, routh_exact, scale_up
from mbd.analysis.intervals import NotEnclosable, bounds, enclose, interval, precision
from mbd.analysis.regions import (
    Disc,
    HalfPlane,
    Hurwitz,
    Hyperbola,
    Sector,
    UnitDisc,
)
from mbd.analysis.routh import hurwitz_stable

REGIONS = [
    Hurwitz(),
    HalfPlane(0.3),
    Sector(0.4),
    Disc(2.0),
    UnitDisc(),
    Hyperbola(0.5, 0.5),
    Hyperbola(0.2, 0.9),
    Hyperbola(1.0, 0.3),
    HalfPlane(0.1) & Sector(0.3),
]


def inside(region, z):
    """Where a root lies, from the definitions of the regions (independent formulas)."""
    x, y = z.real, z.imag
    if isinstance(region, Hurwitz):
        return -x
    if isinstance(region, HalfPlane):
        return -x - region.sigma
    if isinstance(region, Sector):
        return math.acos(region.zeta) - abs(math.atan2(y, -x))
    if isinstance(region, Disc):
        return region.radius - abs(z)
    if isinstance(region, Hyperbola):
        b = region.sigma * math.tan(math.acos(region.zeta))
        return (x * x / region.sigma**2 - y * y / b**2 - 1) if x < 0 else -1.0
    return min(inside(p, z) for p in region.parts)


@pytest.mark.parametrize("region", REGIONS, ids=lambda r: r.describe())
def test_exact_root_location_agrees_with_the_roots_placed_by_hand(region):
    rng = np.random.default_rng(11)
    checked = 0
    for n in (1, 2, 3, 4, 5, 6, 8):
        for _ in range(25):
            roots = []
            for _ in range(n // 2):
                z = complex(-rng.uniform(-0.5, 3), rng.uniform(0, 3))
                roots += [z, z.conjugate()]
            if n % 2:
                roots.append(complex(-rng.uniform(-0.5, 3), 0))
            margins = [inside(region, z) for z in roots]
            if min(abs(m) for m in margins) < 1e-6:
                continue  # the float coefficients below move roots by ~1e-15
            a = np.poly(roots).real[::-1] * rng.choice([-1.0, 1.0])
            assert region.exact_inside([Fraction(x) for x in a]) == (min(margins) > 0)
            checked += 1
    assert checked > 120


def test_exact_routh_sees_what_floating_point_cannot():
    # (s + 1)(s^2 + eps s + 1), eps = 1e-20: Hurwitz; in doubles 1 + eps == 1 and the
    # polynomial becomes (s + 1)(s^2 + 1), roots on the axis
    eps = Fraction(1, 10**20)
    exact = [1 + 0 * eps, 1 + eps, 1 + eps, Fraction(1)]  # ascending: 1, 1+eps, 1+eps, 1
    assert routh_exact(exact)
    assert not hurwitz_stable(np.array([float(x) for x in exact]))
    assert not routh_exact([Fraction(1), Fraction(1), Fraction(1), Fraction(1)])  # +-j


def test_inner_regions_are_inside_and_within_1e_15():
    mpmath.mp.dps = 50
    for zeta in (0.05, 0.3, 0.5, 1 / 3, 0.7071067811865476, 0.9, 0.999):
        c, s = Sector(zeta).rational_direction
        assert c * c + s * s == 1  # a point of the unit circle, exactly
        theta = mpmath.acos(mpmath.mpf(zeta))
        inner = mpmath.atan2(mpmath.mpf(s.numerator) / s.denominator,
                             mpmath.mpf(c.numerator) / c.denominator)  # fmt: skip
        assert theta - mpmath.mpf("1e-15") < inner <= theta
    for sigma, zeta in ((0.5, 0.5), (0.2, 0.9), (1.0, 0.3), (1.0, 0.7071067811865476)):
        h = Hyperbola(sigma, zeta)
        b = mpmath.mpf(sigma) * mpmath.sqrt(1 - mpmath.mpf(zeta) ** 2) / mpmath.mpf(zeta)
        inner = mpmath.mpf(h.rational_b.numerator) / h.rational_b.denominator
        assert b * (1 - mpmath.mpf("1e-15")) < inner <= b and h.rational_b != Fraction(sigma)


def test_outward_boxes_contain_the_scaled_box_and_scalings_round_up():
    rng = np.random.default_rng(5)
    for _ in range(200):
        lo = rng.uniform(-10, 10, 3)
        hi = lo + rng.uniform(1e-6, 5, 3)
        k = float(rng.uniform(0.01, 50))
        out_lo, out_hi = outward_box(lo, hi, k)
        kk = Fraction(k)
        for a, b, x, y in zip(lo, hi, out_lo, out_hi):
            c, h = (Fraction(a) + Fraction(b)) / 2, (Fraction(b) - Fraction(a)) / 2
            assert Fraction(x) <= c - kk * h and c + kk * h <= Fraction(y)
            assert abs(x - float(c - kk * h)) <= 2 * math.ulp(x)
        q = lo + rng.uniform(-3, 4, 3) * (hi - lo)
        exact = max(
            abs(Fraction(x) - (Fraction(a) + Fraction(b)) / 2) / ((Fraction(b) - Fraction(a)) / 2)
            for a, b, x in zip(lo, hi, q)
        )
        k_up = scale_up(lo, hi, q)
        assert Fraction(k_up) >= exact and k_up <= float(exact) * (1 + 4e-16)


EXPRESSIONS = [
    "sqrt(q)*pi + exp(-q)*sin(3*q) - atan(q)/cosh(q)",
    "tanh(q)*asin(q/4) + acos(q/5)*sinh(q/2) + log(1 + q**2) - q**3/7",
    "cos(q)**2 + tan(q/3) + q**(3/2) - 1/(1 + q)",
]


@pytest.mark.parametrize("text", EXPRESSIONS)
def test_enclosures_contain_every_sampled_value(text):
    q = sp.Symbol("q")
    expr = sp.sympify(text, locals={"q": q})
    f = sp.lambdify(q, expr, "math")
    rng = np.random.default_rng(2)
    with precision():
        for _ in range(30):
            a = float(rng.uniform(0.01, 3.5))
            b = a + float(rng.uniform(0, 0.5))
            lo, hi = bounds(enclose(expr, {q: interval(Fraction(a), Fraction(b))}))
            for x in np.linspace(a, b, 41):
                v = f(float(x))
                # math's values are correctly rounded to about 1 ulp
                assert float(lo) - 4 * math.ulp(v) <= v <= float(hi) + 4 * math.ulp(v)
        point = bounds(enclose(expr, {q: interval(Fraction(1, 3))}))
        assert point[1] - point[0] < Fraction(1, 10**40)


def test_no_enclosure_is_guessed():
    q = sp.Symbol("q")
    with precision():
        with pytest.raises(NotEnclosable, match="square root"):
            enclose(sp.sqrt(q), {q: interval(-1, 1)})
        with pytest.raises(NotEnclosable, match="no interval enclosure"):
            enclose(sp.gamma(q), {q: interval(1, 2)})
        with pytest.raises(NotEnclosable, match="no interval for"):
            enclose(q + sp.Symbol("r"), {q: interval(1, 2)})


def test_plain_numbers_are_taken_exactly_and_text_is_never_read():
    # coefficients built in code may be Python numbers; text must go through the parser
    q = sp.Symbol("q")
    family = ExactFamily.of([1, 0.1, Fraction(2, 3) * q], [q])
    assert family.at([Fraction(3)]) == [1, Fraction(0.1), 2]  # 0.1: the binary rational
    with precision():
        assert bounds(enclose(0.1, {})) == (Fraction(0.1), Fraction(0.1))
        assert bounds(enclose(7, {})) == (7, 7)
        with pytest.raises(TypeError, match="mbd.expressions.parse"):
            enclose("__import__('os')", {})
    with pytest.raises(TypeError, match="mbd.expressions.parse"):
        ExactFamily.of(["q + 1"], [q])


def test_root_discs_hold_every_root_placed_by_hand():
    # the union of the Gerschgorin discs holds every root; the roots are known here
    # because the polynomials are built from them (exact rational products)
    from mbd.analysis.root_inclusion import all_roots_discs

    rng = np.random.default_rng(9)
    for n in (2, 5, 9, 16):
        for refine in (False, True):
            pool = sorted({Fraction(-i, j) for i in range(1, 30) for j in range(1, 9)})
            roots = [pool[k] for k in rng.choice(len(pool), n, replace=False)]
            coeffs = [Fraction(1)]
            for r in roots:  # multiply by (s - r), ascending
                coeffs = [-r * coeffs[0]] + [
                    coeffs[i - 1] - r * coeffs[i] for i in range(1, len(coeffs))
                ] + [coeffs[-1]]  # fmt: skip
            discs = all_roots_discs(coeffs, refine)
            for r in roots:
                assert any((r - re) ** 2 + im**2 <= rho**2 for re, im, rho in discs)
        # distinct roots: the 200-bit discs are tiny
        assert max(rho for *_, rho in all_roots_discs(coeffs, True)) < Fraction(1, 10**20)


@pytest.mark.parametrize("region", [Sector(0.4), Hyperbola(0.5, 0.5)], ids=lambda r: r.describe())
def test_high_degree_centre_is_decided_by_discs(region):
    # degree 24, above the degree of the algebraic tests: Gerschgorin discs decide
    rng = np.random.default_rng(12)
    roots = []
    for _ in range(12):
        z = complex(-rng.uniform(1.5, 3), rng.uniform(0, 0.5))
        roots += [z, z.conjugate()]
    assert min(inside(region, z) for z in roots) > 0.1
    a = np.poly(roots).real[::-1]
    assert region.exact_inside([Fraction(x) for x in a])
    a = np.poly(roots[:-2] + [complex(0.1, 1), complex(0.1, -1)]).real[::-1]
    assert not region.exact_inside([Fraction(x) for x in a])
