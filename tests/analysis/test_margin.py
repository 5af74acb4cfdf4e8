"""Certified margin brackets against answers nobody here computed.

Textbook references (theorems whose closed forms give the margins):

- Kharitonov's theorem: V. L. Kharitonov, "Asymptotic stability of an equilibrium
  position of a family of systems of linear differential equations", Differential'nye
  Uravneniya 14 (1978) 2086-2088; B. R. Barmish, *New Tools for Robustness of Linear
  Systems* (Macmillan 1994), Ch. 5; S. P. Bhattacharyya, H. Chapellat, L. H. Keel,
  *Robust Control: The Parametric Approach* (Prentice Hall 1995), Ch. 5.
- The Routh-Hurwitz conditions of degree 3 and 4 (a2 a1 > a3 a0; a3 a2 a1 > a1^2 a4 +
  a3^2 a0), E. J. Routh, *A Treatise on the Stability of a Given State of Motion* (1877);
  Bhattacharyya-Chapellat-Keel Ch. 1.
- The edge theorem (A. C. Bartlett, C. V. Hollot, H. Lin, "Root locations of an entire
  polytope of polynomials: it suffices to check the edges", Math. Control Signals Systems
  1 (1988) 61-71; Barmish Ch. 12; Bhattacharyya-Chapellat-Keel Ch. 6): used for the
  brute-force bracket of affine families.

Published families: the Polynomial Toolbox 2.5 for MATLAB demo on parametric uncertainty
(PolyX 2000), Examples 2, 5, 6 and 7 (a degree-6 interval polynomial, a polytope, a
multilinear and a polynomial family).  The chapter numbers are as we know them; we could
not consult the books here, so no page numbers are given.  Every expected value below is
computed in the test from the closed form or by numpy.roots, never by the code under test.
"""

import math

import mpmath
import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from mbd.analysis.box import ParameterBox
from mbd.analysis.gamma import analyse
from mbd.analysis.margin import margin_bracket
from mbd.analysis.polynomial import CharPoly, from_expression
from mbd.analysis.regions import HalfPlane, Hurwitz, Hyperbola, Sector


def max_real(desc):
    return np.roots(desc).real.max()


def roots_many(a):
    """numpy.roots of many rows at once (ascending coefficients, a_n != 0): the same
    companion-matrix eigenvalues, batched, written here independently of the code."""
    a = np.atleast_2d(a)
    n = a.shape[1] - 1
    comp = np.zeros((a.shape[0], n, n))
    comp[:, 0, :] = -a[:, n - 1 :: -1] / a[:, -1:]
    comp[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    return np.linalg.eigvals(comp)


def unstable_rows(region, a):
    return region.margin(roots_many(a)).min(axis=1) < 0


def kharitonov_vertices(centre, half, k):
    """The four Kharitonov coefficient vectors (ascending) of the box scaled by k."""
    lo, hi = centre - k * half, centre + k * half
    pats = ((0, 0, 1, 1), (1, 1, 0, 0), (1, 0, 0, 1), (0, 1, 1, 0))
    idx = np.arange(len(centre)) % 4
    return [np.where(np.array(p)[idx] == 1, hi, lo) for p in pats]


def kharitonov_unstable(centre, half, k):
    return bool((roots_many(np.array(kharitonov_vertices(centre, half, k))).real >= 0).any())


def test_interval_cubic_margin_is_the_root_of_the_hurwitz_quadratic():
    # s^3 + a2 s^2 + a1 s + a0, a2 in [2, 4], a1 in [3, 5], a0 in [1, 3]: the binding
    # Kharitonov polynomial has a2, a1 low and a0 high (Routh: a2 a1 > a0), so
    # (3 - k)(4 - k) = 2 + k, k^2 - 8 k + 10 = 0
    p = from_expression("s^3 + a2*s^2 + a1*s + a0", ["a0", "a1", "a2"])
    box = ParameterBox.parse(["a0=1:3", "a1=3:5", "a2=2:4"])
    k_star = 4 - math.sqrt(6)
    r = analyse(p, Hurwitz(), box)
    assert r.stable is True and r.certificate.startswith("Kharitonov")
    assert r.margin <= k_star <= r.margin_upper
    assert r.margin_upper / r.margin - 1 <= 1e-6
    assert abs(r.margin - k_star) / k_star < 1e-8
    w = r.witness
    assert w["a2"] * w["a1"] < w["a0"]  # the witness fails Routh-Hurwitz
    assert max_real([1, w["a2"], w["a1"], w["a0"]]) > 0


def test_interval_quartic_margin_from_the_hurwitz_condition_of_each_kharitonov_polynomial():
    # monic quartic: Hurwitz iff a_i > 0 and a3 a2 a1 > a1^2 + a3^2 a0; each Kharitonov
    # polynomial of the scaled box is affine in k, so its condition is a cubic in k
    centre = np.array([1.0, 4.0, 7.0, 4.0, 1.0])  # (s + 1)^4
    half = np.array([0.3, 0.5, 0.5, 0.4, 0.0])
    names = ["a0", "a1", "a2", "a3"]
    p = from_expression("s^4 + a3*s^3 + a2*s^2 + a1*s + a0", names)
    box = ParameterBox.from_ranges(
        {n: (c - h, c + h) for n, c, h in zip(names, centre[:4], half[:4])}
    )
    first = math.inf
    for pat in ((0, 0, 1, 1), (1, 1, 0, 0), (1, 0, 0, 1), (0, 1, 1, 0)):
        sign = np.where(np.array(pat)[np.arange(5) % 4] == 1, 1.0, -1.0)
        a = [np.polynomial.Polynomial([c, s * h]) for c, s, h in zip(centre, sign, half)]
        cond = a[3] * a[2] * a[1] - a[1] ** 2 * a[4] - a[3] ** 2 * a[0]
        ks = [z.real for z in cond.roots() if abs(z.imag) < 1e-12 and z.real > 0]
        pos = [(-a[i].coef[0] / a[i].coef[1]) for i in range(4) if a[i].coef[1] < 0]
        first = min([first, *ks, *pos])
    r = analyse(p, Hurwitz(), box)
    assert r.margin <= first <= r.margin_upper
    assert abs(r.margin - first) / first < 1e-8


def test_degree_six_interval_polynomial_margin_agrees_with_numpy_roots_on_kharitonov():
    # the family of the issue: monic, six independent coefficient intervals
    nominal = np.poly([-1, -2, -3, -1 + 1j, -1 - 1j, -0.5]).real[::-1]  # ascending
    half = 0.08 * nominal[:6]
    names = [f"a{i}" for i in range(6)]
    expr = "s^6 + " + " + ".join(f"a{i}*s^{i}" for i in range(5, -1, -1))
    p = from_expression(expr, names)
    box = ParameterBox.from_ranges({n: (c - h, c + h) for n, c, h in zip(names, nominal[:6], half)})
    centre, hw = nominal.copy(), np.append(half, 0.0)
    # independent: bisection on k with numpy.roots of the four Kharitonov polynomials
    k_ref = brentq(lambda k: 0.5 - kharitonov_unstable(centre, hw, k), 0.0, 50.0, xtol=1e-13)
    r = analyse(p, Hurwitz(), box)
    assert r.margin <= k_ref * (1 + 1e-9) and r.margin_upper >= k_ref * (1 - 1e-9)
    assert r.margin_upper / r.margin - 1 <= 1e-6
    assert kharitonov_unstable(centre, hw, r.margin_upper * 1.001)
    assert not kharitonov_unstable(centre, hw, r.margin * (1 - 1e-6))


def test_factored_multilinear_family_bracket_contains_the_analytic_margin():
    # (s + 1 + q1)(s^2 + (1.4 + q2) s + 1 + q3): damping of the quadratic > 0.4 fails at
    # (q2, q3) = (-0.1 k, 0.1 k) with (1.4 - x)^2 = 0.64 (1 + x), x = 0.1 k = 0.44
    p = from_expression("(s + 1 + q1)*(s^2 + (1.4 + q2)*s + 1 + q3)", ["q1", "q2", "q3"])
    box = ParameterBox.parse(["q1=-0.1:0.1", "q2=-0.1:0.1", "q3=-0.1:0.1"])
    r = analyse(p, Sector(0.4), box)
    assert r.stable is True
    assert r.margin <= 4.4 <= r.margin_upper
    assert r.margin_upper / r.margin - 1 <= 1e-3
    w = r.witness
    assert 1.4 + w["q2"] < 0.8 * math.sqrt(1 + w["q3"])  # below the damping: a true witness


def test_hyperbola_margin_of_a_second_order_family_in_closed_form():
    # s^2 + q s + 1, q < 2: roots -q/2 +- j sqrt(1 - q^2/4) are inside the hyperbola
    # x^2/sigma^2 - y^2/b^2 > 1 (b = sigma tan(arccos zeta)) iff
    # q^2 (1/(4 sigma^2) + 1/(4 b^2)) > 1 + 1/b^2
    # (in 40 digits: the certified witness lies within a few ulps of the boundary)
    mpmath.mp.dps = 40
    sigma, zeta = mpmath.mpf("0.5"), mpmath.mpf("0.5")
    b = sigma * mpmath.tan(mpmath.acos(zeta))
    q_star = mpmath.sqrt((1 + 1 / b**2) / (1 / (4 * sigma**2) + 1 / (4 * b**2)))
    p = from_expression("s^2 + q*s + 1", ["q"])
    box = ParameterBox.parse(["q=1.4:1.8"])
    k_star = (mpmath.mpf("1.6") - q_star) / mpmath.mpf("0.2")  # the real-root side is farther
    r = analyse(p, Hyperbola(0.5, 0.5), box)
    assert r.stable is True
    assert r.margin <= k_star <= r.margin_upper and r.margin_upper / r.margin - 1 <= 1e-6
    assert r.witness["q"] < q_star
    r = analyse(p, Hyperbola(0.5, 0.5), ParameterBox.parse(["q=1.2:1.8"]))
    k_star = (mpmath.mpf("1.5") - q_star) / mpmath.mpf("0.3")
    assert r.stable is False and r.margin <= k_star <= r.margin_upper


# Families published with the Polynomial Toolbox 2.5 for MATLAB (PolyX Ltd., M. Sebek and
# Z. Hurak, 2000), demo "poldemorobpar" on parametric uncertainty, Examples 2, 5, 6, 7: the
# data are theirs, every expected value is recomputed here independently.


def test_polyx_example_2_degree_six_interval_polynomial():
    lo = np.array([0.45, 1.95, 2.95, 5.95, 3.95, 3.95])
    hi = np.array([0.55, 2.05, 3.05, 6.05, 4.05, 4.05])
    names = [f"a{i}" for i in range(6)]
    p = family([*sp.symbols(names), 1], names)
    box = ParameterBox.from_ranges({n: (a, b) for n, a, b in zip(names, lo, hi)})
    centre, hw = np.append((lo + hi) / 2, 1.0), np.append((hi - lo) / 2, 0.0)
    k_ref = brentq(lambda k: 0.5 - kharitonov_unstable(centre, hw, k), 0.0, 5.0, xtol=1e-13)
    r = analyse(p, Hurwitz(), box)
    assert r.stable is True  # k* is about 1.095: robustly stable, with little to spare
    assert r.margin <= k_ref * (1 + 1e-9) and r.margin_upper >= k_ref * (1 - 1e-9)
    assert r.margin_upper / r.margin - 1 <= 1e-6
    assert kharitonov_unstable(centre, hw, r.margin_upper * 1.001)


def test_polyx_example_5_leading_coefficient_changes_sign_inside_the_box():
    # the demo reads robust stability off value-set plots for 0 <= w <= 1.5; the
    # leading coefficient 1 + 2 q1 - q2 + 2 q3 is negative at a vertex, where numpy.roots
    # finds a root in the right half plane: not robustly stable, with a witness
    expr = (
        "3 + q1 - q2 + 2*q3 + (3 + 3*q1 + q2 + q3)*s + (3 + 3*q1 - 3*q2 + q3)*s^2"
        " + (1 + 2*q1 - q2 + 2*q3)*s^3"
    )
    p = from_expression(expr, ["q1", "q2", "q3"])
    box = ParameterBox.parse([f"q{i}=-0.245:0.245" for i in (1, 2, 3)])
    vertex = np.array([-0.245, 0.245, -0.245])
    assert max_real(p.coefficients(vertex[None])[0][::-1]) > 0
    r = analyse(p, Hurwitz(), box)
    assert r.stable is False and r.margin_upper <= 1
    w = np.array([r.witness[k] for k in ("q1", "q2", "q3")])
    a = p.coefficients(w[None])[0]
    assert a[-1] == 0 or max_real(a[::-1]) > 0
    # the margin (where a3 > 0 holds): a3 = 1 - 5 (0.245 k) at that vertex, k < 1/1.225
    br = margin_bracket(p, Hurwitz(), box)
    assert br.k_lo <= 1 / 1.225 and br.k_hi < 1


def test_polyx_example_6_multilinear_margin_in_closed_form():
    # s^2 + (1 + q1 q2) s + 1 + q1 + q2, q in [0, 1]^2: second order is Hurwitz iff the
    # coefficients are positive; 1 + q1 + q2 > 0 fails first, at q = 0.5 - 0.5 k: k* = 2
    p = from_expression("s^2 + (1 + q1*q2)*s + 1 + q1 + q2", ["q1", "q2"])
    r = analyse(p, Hurwitz(), ParameterBox.parse(["q1=0:1", "q2=0:1"]))
    assert r.stable is True
    assert r.margin <= 2 <= r.margin_upper and r.margin_upper / r.margin - 1 <= 1e-6
    assert 1 + r.witness["q1"] + r.witness["q2"] < 0


def test_polyx_example_7_polynomial_dependence_against_the_coefficient_signs():
    # p0 + (q1^3 + q1) p1 + (q2^3 - q2^2) p2 + q1 q2 p3; second order: Hurwitz iff all
    # three coefficients share a sign.  Reference: bisection on k with the coefficient
    # signs on a dense grid of the scaled box (no roots, no code under test)
    expr = "(1 + s + s^2) + (q1^3 + q1)*(1 + s) + (q2^3 - q2^2)*(1 - s) + q1*q2*(1 - s + s^2)"
    p = from_expression(expr, ["q1", "q2"])
    box = ParameterBox.parse(["q1=-0.5:0.5", "q2=-0.5:0.5"])

    def unstable(k):
        g = np.linspace(-0.5 * k, 0.5 * k, 801)
        q1, q2 = np.meshgrid(g, g)
        a0 = 1 + (q1**3 + q1) + (q2**3 - q2**2) + q1 * q2
        a1 = 1 + (q1**3 + q1) - (q2**3 - q2**2) - q1 * q2
        a2 = 1 + q1 * q2
        return bool(np.any((a0 <= 0) | (a1 <= 0) | (a2 <= 0)))

    lo, hi = 0.0, 4.0
    for _ in range(40):
        lo, hi = (lo, 0.5 * (lo + hi)) if unstable(0.5 * (lo + hi)) else (0.5 * (lo + hi), hi)
    r = analyse(p, Hurwitz(), box)
    assert r.margin <= hi * (1 + 1e-9)  # never above the grid's first sign change
    assert r.margin_upper >= lo * (1 - 1e-3)  # the grid can miss a corner by its spacing
    assert r.margin_upper / r.margin - 1 <= 1e-6


# ------------------------------------------------------------------ property tests
def _brute_unstable_scale(p, region, box, k_top, n=3000, seed=0):
    """Smallest scale of an unstable point among dense samples of Q(k_top) (vertices,
    edges and the interior; numpy.roots): an upper bound of the true margin."""
    rng = np.random.default_rng(seed)
    big = box.scaled(k_top)
    pts = [big.vertices()]
    u = rng.uniform(-1, 1, (n, box.dim))
    for j in range(box.dim):  # faces: one coordinate at +-1
        f = u[: n // (2 * box.dim)].copy()
        f[:, j] = np.sign(f[:, j])
        pts.append(box.center + f * big.half_width)
    for frac in (0.25, 0.5, 0.75, 1.0):  # nested shells
        pts.append(box.center + frac * u * big.half_width)
    q = np.concatenate(pts)
    bad = unstable_rows(region, p.coefficients(q))
    if not bad.any():
        return math.inf
    return float(box.scale_of(q[bad]).min())


def _edge_margin(p, region, box, k_hi):
    """Affine families: by the edge theorem Q(k) is stable iff its edges are; bisection on
    k with dense numpy.roots sampling of every edge (a brute-force estimate of k*)."""

    t = np.linspace(0, 1, 301)[:, None]

    def unstable(k):
        b = box.scaled(k)
        q = np.concatenate([qa + t * (qb - qa) for qa, qb in b.edges()])
        return bool(unstable_rows(region, p.coefficients(q)).any())

    lo, hi = 0.0, k_hi
    for _ in range(24):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return hi


def _check_bracket(p, region, box, br):
    assert br.k_lo <= br.k_hi
    if br.witness is not None:  # the witness is real and inside Q(k_hi)
        roots = np.roots(p.coefficients(br.witness[None])[0][::-1])
        assert region.margin(roots).min() < 0
        assert box.scale_of(br.witness)[0] <= br.k_hi * (1 + 1e-12)
    top = br.k_hi if math.isfinite(br.k_hi) else br.k_lo
    brute = _brute_unstable_scale(p, region, box, max(top * 1.5, 1e-3))
    assert br.k_lo <= brute * (1 + 1e-9), "certified margin above a sampled unstable point"


def family(coeffs, names):
    """A CharPoly from SymPy coefficients (ascending), built without the expression parser."""
    return CharPoly(tuple(sp.sympify(c) for c in coeffs), tuple(names))


coef = st.floats(0.05, 0.6)
SETTINGS = {
    "deadline": None,
    "database": None,
    "suppress_health_check": [HealthCheck.too_slow],
}


@settings(max_examples=60, **SETTINGS)
@given(
    roots=st.lists(st.floats(0.3, 3.0), min_size=3, max_size=5),
    rel=st.lists(coef, min_size=5, max_size=5),
)
def test_property_interval_polynomials(roots, rel):
    nominal = np.poly(-np.array(roots)).real[::-1]  # ascending, monic, Hurwitz
    n = len(roots)
    names = [f"a{i}" for i in range(n)]
    p = family([*sp.symbols(names), 1], names)
    half = np.array(rel[:n]) * nominal[:n]
    box = ParameterBox.from_ranges({m: (c - h, c + h) for m, c, h in zip(names, nominal[:n], half)})
    br = margin_bracket(p, Hurwitz(), box)
    _check_bracket(p, Hurwitz(), box, br)
    assert br.k_hi / br.k_lo - 1 <= 1e-6
    centre, hw = nominal.copy(), np.append(half, 0.0)
    assert kharitonov_unstable(centre, hw, br.k_hi * 1.001)
    assert not kharitonov_unstable(centre, hw, br.k_lo)


@settings(max_examples=30, **SETTINGS)
@given(
    roots=st.lists(st.floats(0.3, 3.0), min_size=3, max_size=4),
    gains=st.lists(st.floats(-1.0, 1.0), min_size=12, max_size=12),
    zeta=st.sampled_from([None, 0.2]),
)
def test_property_affine_families(roots, gains, zeta):
    n, m = len(roots), 3
    nominal = np.poly(-np.array(roots)).real[::-1]
    g = np.array(gains[: n * m]).reshape(n, m) * nominal[:n, None] * 0.3
    q = sp.symbols("q0:3")
    coeffs = [float(nominal[k]) + sum(float(g[k, j]) * q[j] for j in range(m)) for k in range(n)]
    p = family([*coeffs, 1], [str(x) for x in q])
    box = ParameterBox.parse([f"q{j}=-0.5:0.5" for j in range(m)])
    region = Hurwitz() if zeta is None else Sector(zeta)
    if not region.stable(p.coefficients(box.center[None]))[0]:
        return
    br = margin_bracket(p, region, box, k_max=20.0)
    _check_bracket(p, region, box, br)
    if math.isfinite(br.k_hi):
        k_edges = _edge_margin(p, region, box, br.k_hi * 1.01)
        assert br.k_lo <= k_edges * (1 + 1e-6)
        assert br.k_hi >= k_edges * (1 - 1e-3)


@settings(max_examples=40, **SETTINGS)
@given(
    roots=st.lists(st.floats(0.3, 3.0), min_size=3, max_size=5),
    mix=st.lists(st.integers(0, 6), min_size=5, max_size=5),
    w=st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
    region=st.sampled_from([Hurwitz(), Sector(0.2), HalfPlane(0.05)]),
)
def test_property_multilinear_families(roots, mix, w, region):
    n = len(roots)
    nominal = np.poly(-np.array(roots)).real[::-1]
    q1, q2, q3 = q = sp.symbols("q1:4")
    monomials = [q1 * q2, q2 * q3, q1 * q3, q1 * q2 * q3, q1, q2, q3]
    coeffs = [
        float(nominal[k])
        + 0.5 * w[k] * float(nominal[k]) * monomials[mix[k]]
        + 0.3 * w[k + 1] * float(nominal[k]) * monomials[(mix[k] + 1) % 7]
        for k in range(n)
    ]
    coeffs[0] += 0.2 * w[5] * q1 * q2 * q3  # every family is genuinely multilinear
    p = family([*coeffs, 1], [str(x) for x in q])
    box = ParameterBox.parse(["q1=-0.5:0.5", "q2=-0.5:0.5", "q3=-0.5:0.5"])
    br = margin_bracket(p, region, box, k_max=20.0)
    _check_bracket(p, region, box, br)


@pytest.mark.parametrize("budget", [1, 200_000])
def test_stable_only_with_proof_false_only_with_witness(budget):
    p = from_expression(
        "s^4 + (3+q1*q2)*s^3 + (5 + q2*q3 + q1)*s^2 + (3 + q1*q3)*s + 1 + q1*q2*q3",
        ["q1", "q2", "q3"],
    )
    box = ParameterBox.parse(["q1=-0.8:0.8", "q2=-0.8:0.8", "q3=-0.8:0.8"])
    r = analyse(p, Hurwitz(), box, budget=budget)
    if budget == 1:
        assert r.stable == "unknown" and r.margin < 1 < r.margin_upper
    else:
        assert r.stable is True and r.margin >= 1
    wide = ParameterBox.parse(["q1=-2:2", "q2=-2:2", "q3=-2:2"])
    r = analyse(p, Hurwitz(), wide, budget=budget)
    assert r.stable is False and r.margin_upper <= 1
    q = np.array([r.witness[k] for k in ("q1", "q2", "q3")])
    assert max_real(p.coefficients(q[None])[0][::-1]) > 0


def test_reported_margin_is_the_scaling_that_passed_the_exact_pass():
    # the bracket's ends are re-derived here: the outward-rounded box of k_lo holds the
    # exact scaled box and is proved again; the witness is certified again and lies in
    # the box scaled by k_hi (exact arithmetic)
    from fractions import Fraction

    from mbd.analysis.certificate import BernsteinFamily, exclude_zero
    from mbd.analysis.exact import outward_box
    from mbd.analysis.witness import certified_witness

    p = from_expression("(s + 1 + q1)*(s^2 + (1.4 + q2)*s + 1 + q3)", ["q1", "q2", "q3"])
    box = ParameterBox.parse(["q1=-0.1:0.1", "q2=-0.1:0.1", "q3=-0.1:0.1"])
    br = margin_bracket(p, Sector(0.4), box)
    assert br.k_lo <= 4.4 <= br.k_hi and br.exact_cells > 0
    lo, hi = outward_box(box.lo, box.hi, br.k_lo)
    for a, b, x, y in zip(box.lo, box.hi, lo, hi):
        c, h = (Fraction(a) + Fraction(b)) / 2, (Fraction(b) - Fraction(a)) / 2
        assert Fraction(x) <= c - Fraction(br.k_lo) * h and c + Fraction(br.k_lo) * h <= y
    again = exclude_zero(BernsteinFamily(p), Sector(0.4), np.array(lo), np.array(hi))
    assert again.status == "proved"
    assert certified_witness(p, Sector(0.4), br.witness) is not None
    c, h = box.center, box.half_width
    k_w = max(abs(Fraction(float(q)) - Fraction(float(m))) / Fraction(float(r))
              for q, m, r in zip(br.witness, c, h))  # fmt: skip
    assert k_w <= Fraction(br.k_hi)


def test_square_root_coefficient_margin_in_closed_form():
    # s^3 + sqrt(q) s^2 + (1 + q) s + 2: Hurwitz iff sqrt(q) (1 + q) > 2 (Routh, degree
    # 3), increasing in q and equal at q = 1; on q in [1.2, 2] the margin is (1.6 - 1) / 0.4
    p = from_expression("s^3 + sqrt(q)*s^2 + (1 + q)*s + 2", ["q"])
    r = analyse(p, Hurwitz(), ParameterBox.parse(["q=1.2:2"]))
    assert r.stable is True and "interval enclosures" in r.certificate
    assert r.margin <= 1.5 <= r.margin_upper and r.margin_upper / r.margin - 1 <= 1e-6
    assert math.sqrt(r.witness["q"]) * (1 + r.witness["q"]) < 2
    r = analyse(p, Hurwitz(), ParameterBox.parse(["q=0.9:2"]))  # q = 1 inside: a witness
    assert r.stable is False and r.margin <= 0.45 / 0.55 <= r.margin_upper


def test_irrational_constant_is_certified_by_intervals():
    # s^2 + pi q s + 1: Hurwitz iff q > 0; on q in [0.5, 1.5] the margin is 2
    p = from_expression("s^2 + pi*q*s + 1", ["q"])
    r = analyse(p, Hurwitz(), ParameterBox.parse(["q=0.5:1.5"]))
    assert r.stable is True and "interval enclosures" in r.certificate
    assert r.margin <= 2 <= r.margin_upper and r.margin_upper / r.margin - 1 <= 1e-6
