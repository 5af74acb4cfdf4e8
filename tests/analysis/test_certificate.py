"""Bernstein forms, the certified zero exclusion and the hyperbola's root-free test.

References: direct evaluation of the polynomials on dense grids and numpy.roots; nothing
here is checked against the code under test.
"""

from fractions import Fraction
from math import comb

import numpy as np
import pytest

import mbd.analysis.certificate as certificate
from mbd.analysis.bernstein import bernstein_from_monomial, bernstein_from_values, split_half
from mbd.analysis.box import ParameterBox
from mbd.analysis.certificate import BernsteinFamily, exclude_zero, verify_cover
from mbd.analysis.exact_cover import ExactRootTensor, restriction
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


# ------------------------------------------------------------------ the exact pass
def test_restriction_matrices_are_de_casteljau_halvings():
    # the blossom matrix of a dyadic cell against repeated halving (split_half) and
    # against direct evaluation of the Bernstein form at the cell's ends
    rng = np.random.default_rng(4)
    for d in (1, 2, 3, 6):
        b = rng.normal(size=d + 1)
        for level in (1, 2, 3):
            for j in range(2**level):
                x = b.copy()
                for bit in reversed(range(level)):
                    low, up = split_half(x, 0)
                    x = up if (j >> bit) & 1 else low
                m = np.array(restriction(d, level, j), dtype=float) / 2.0 ** (level * d)
                np.testing.assert_allclose(m @ b, x, atol=1e-13)
                ends = _bernstein_eval(b, np.array([j, j + 1]) / 2**level)
                np.testing.assert_allclose((m @ b)[[0, -1]], ends, atol=1e-13)


def test_exact_tensor_is_the_bernstein_form_of_the_cleared_polynomial():
    # G(t, q) = D(t)^n P(N(t)/D(t), q) evaluated directly (numpy, the curve of the
    # sector's rational inner direction) against the exact tensor's Bernstein form
    p = from_expression(FACTORED, ["q1", "q2", "q3"])
    lo, hi = np.array([-0.1, -0.2, -0.1]), np.array([0.1, 0.3, 0.2])
    curve = Sector(0.4).rational_boundary(Fraction(1))[0]
    tensor = ExactRootTensor(
        p.exact, (1, 1, 1), [Fraction(x) for x in lo], [Fraction(x) for x in hi], curve
    )
    scale = float(max(abs(int(v)) for v in tensor.re.flat))
    bern = (tensor.re.astype(float) + 1j * tensor.im.astype(float)) / scale
    num = np.array([complex(float(a), float(b)) for a, b in curve[0]])
    den = np.array([complex(float(a), float(b)) for a, b in curve[1]])
    rng = np.random.default_rng(8)
    values, forms = [], []
    for _ in range(50):
        t, u = rng.uniform(0, 1), rng.uniform(0, 1, 3)
        q = lo + u * (hi - lo)
        n_t, d_t = np.polyval(num[::-1], t), np.polyval(den[::-1], t)
        a = p.coefficients(q[None])[0]
        values.append(sum(a[k] * n_t**k * d_t ** (3 - k) for k in range(4)))
        weights = [comb(3, i) * t**i * (1 - t) ** (3 - i) for i in range(4)]
        for x in u:
            weights = np.multiply.outer(weights, [1 - x, x])
        forms.append(np.sum(bern * weights))
    ratio = np.array(values) / np.array(forms)
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)  # one positive scale
    assert ratio[0].real > 0 and abs(ratio[0].imag) < 1e-12 * abs(ratio[0])


@pytest.mark.parametrize("region, k_star", [(Hurwitz(), 10.0), (Sector(0.4), 4.4)])
def test_exact_refinement_alone_proves_and_refuses(region, k_star):
    # the exact pass's own branch and bound, started from the whole box: a proof below
    # the analytic margin, no proof above it (where a root crosses the boundary)
    p = from_expression(FACTORED, ["q1", "q2", "q3"])
    box = ParameterBox.parse(["q1=-0.1:0.1", "q2=-0.1:0.1", "q3=-0.1:0.1"])
    curve = region.rational_boundary(Fraction(1))[0]
    for k, expected in ((0.95 * k_star, True), (1.05 * k_star, False)):
        b = box.scaled(k)
        tensor = ExactRootTensor(
            p.exact, (1, 1, 1), [Fraction(x) for x in b.lo], [Fraction(x) for x in b.hi], curve
        )
        whole = ((0,) * 4, (0,) * 4)
        assert not tensor.excludes(*whole, 1.0 + 0j)
        ok, used = tensor.refine(*whole, 4000)
        assert ok == expected and used > 1


def test_the_exact_pass_refuses_what_a_wrong_search_covers(monkeypatch):
    # (s + 1)(s^2 + q s + 1) on q in [0, 1]: at q = 0 the roots +-j lie on the boundary,
    # so the closed box is not Hurwitz.  A search that errs (here its float coefficients
    # are shifted, as rounding or a bug could) covers the box; the exact pass must not
    # sign it.  Without the exact pass this test fails.
    p = from_expression("(s + 1)*(s^2 + q*s + 1)", ["q"])
    fam = BernsteinFamily(p)
    true_tensor = BernsteinFamily.coefficient_tensor

    def wrong(self, lo, hi):
        b = true_tensor(self, lo, hi).copy()
        b[1] += 0.01  # s^3 + s^2 + 1.01 s + 1 looks Hurwitz at q = 0
        return b

    monkeypatch.setattr(BernsteinFamily, "coefficient_tensor", wrong)
    lo, hi = np.array([0.0]), np.array([1.0])
    searched = exclude_zero(fam, Hurwitz(), lo, hi, verify=False)
    assert searched.status == "covered"
    res = exclude_zero(fam, Hurwitz(), lo, hi)
    assert res.status == "unverified" and "exact arithmetic" in res.notes[0]
    # the same wrong search on a box that is truly Hurwitz: the exact pass signs it
    res = exclude_zero(fam, Hurwitz(), np.array([1e-3]), hi)
    assert res.status == "proved" and res.exact_cells >= res.cover.cells


def test_proofs_reach_roots_within_1e_13_of_the_boundary():
    # (s + 1)(s^2 + q s + 1): roots -q/2 +- j sqrt(1 - q^2/4), at distance q/2 from the
    # imaginary axis.  q >= 2e-13 is proved Hurwitz, q = 0 (on the axis) is not proved,
    # q = -1e-13 is a certified witness 5e-14 right of the axis
    p = from_expression("(s + 1)*(s^2 + q*s + 1)", ["q"])
    fam = BernsteinFamily(p)
    hi = np.array([1.0])
    assert exclude_zero(fam, Hurwitz(), np.array([2e-13]), hi).status == "proved"
    assert exclude_zero(fam, Hurwitz(), np.array([0.0]), hi, budget=2000).status == "budget"
    res = exclude_zero(fam, Hurwitz(), np.array([-1e-13]), hi)
    assert res.status == "witness" and 0 < res.witness.root.real < 1e-13


def test_search_margin_is_only_a_search_tolerance(monkeypatch):
    # a lax search tolerance changes how much work the exact pass has, never the verdict
    p = from_expression(FACTORED, ["q1", "q2", "q3"])
    fam = BernsteinFamily(p)
    box = ParameterBox.parse(["q1=-0.1:0.1", "q2=-0.1:0.1", "q3=-0.1:0.1"])
    for margin in (1e-11, 0.0, -1e-3):
        monkeypatch.setattr(certificate, "SEARCH_MARGIN", margin)
        b = box.scaled(4.4 * 0.99)
        assert exclude_zero(fam, Sector(0.4), b.lo, b.hi).status == "proved"
        b = box.scaled(4.4 * 1.01)
        assert exclude_zero(fam, Sector(0.4), b.lo, b.hi).status == "witness"


def test_families_without_an_exact_form_are_not_signed_by_the_bernstein_search():
    # pi q has a Bernstein form in floats but no exact one: the cover stays unverified
    p = from_expression("s^2 + pi*q*s + 1", ["q"])
    fam = BernsteinFamily(p)
    res = exclude_zero(fam, Hurwitz(), np.array([0.5]), np.array([1.5]))
    assert res.status == "unverified" and "rational" in res.notes[0]
    assert verify_cover(fam, Hurwitz(), res).status == "unverified"
