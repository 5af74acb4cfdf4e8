"""Exact rational arithmetic for the certificates: nothing here rounds.

Theory and sources: docs/THEORY.md §13.9.

A floating-point number is an exact binary rational (``Fraction(x)``), so every float that
enters a certificate -- a bound of the box, a scaling ``k``, a coefficient, a point of a
boundary curve -- is used as the rational it is, and every decision below is a sign of an
exact rational.  The module holds

- complex rationals as pairs of Fractions (:data:`Gaussian`) and polynomials over them;
- :class:`ExactFamily`: the coefficients ``a_k(q)`` of a family as polynomials in ``q``
  with rational coefficients (``None`` when they are not);
- root-location tests of one polynomial with rational coefficients: Routh's test
  (:func:`routh_exact`), and the maps that turn a shifted half plane (:func:`shift`), a
  disc (:func:`disc_map`) and a damping sector with a rational direction
  (:func:`sector_map`) into it; the hyperbola by Sturm's theorem
  (:func:`hyperbola_inside`);
- boxes scaled about their centre with outward rounding (:func:`outward_box`) and the
  scaling of a point rounded up (:func:`scale_up`), so that a float ``k_lo`` never claims
  more and a float ``k_hi`` never less than what was verified.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from math import comb

import sympy as sp
from mpmath import iv

from mbd.analysis.intervals import bounds, interval, precision
from mbd.expressions import as_sympy

__all__ = [
    "ExactFamily",
    "Gaussian",
    "disc_map",
    "gauss_poly_mul",
    "hyperbola_inside",
    "outward_box",
    "routh_exact",
    "scale_up",
    "sector_map",
    "shift",
]

#: A complex rational ``re + j im``.
Gaussian = tuple[Fraction, Fraction]

_ZERO = Fraction(0)


def _integers(coeffs: Sequence[Fraction | int]) -> list[int]:
    """The coefficients times the positive lcm of their denominators: integers with the
    same signs and the same roots."""
    den = math.lcm(*(Fraction(x).denominator for x in coeffs))
    return [int(Fraction(x) * den) for x in coeffs]


def _primitive(p: list[int]) -> list[int]:
    """``p`` divided by the (positive) gcd of its coefficients."""
    g = math.gcd(*p)
    return [x // g for x in p] if g > 1 else p


def routh_exact(coeffs: Sequence[Fraction | int]) -> bool:
    """Hurwitz test of a real polynomial in exact arithmetic (ascending powers): the Routh
    array's first column is non-zero and of one sign (E. J. Routh, *A Treatise on the
    Stability of a Given State of Motion*, 1877).  A zero in the first column means a root
    on or right of the imaginary axis, so the answer is then ``False``.

    Fraction-free: each new row is the cross product of the two above it, i.e. the true
    row times the pivot, which is positive while the test runs, and it is divided by the
    gcd of its entries -- integers whose size stays that of the Hurwitz minors.

    Examples
    --------
    >>> routh_exact([Fraction(1), Fraction(29, 2), Fraction(54), Fraction(39)])
    True
    """
    c = _integers(list(reversed(coeffs)))
    if c[0] == 0:
        return False
    if c[0] < 0:
        c = [-x for x in c]
    prev, cur = c[0::2], c[1::2]
    while cur:
        if cur[0] <= 0:
            return False
        nxt = [
            cur[0] * prev[j + 1] - prev[0] * (cur[j + 1] if j + 1 < len(cur) else 0)
            for j in range(len(prev) - 1)
        ]
        prev, cur = cur, _primitive(nxt) if any(nxt) else nxt
    return True


def shift(coeffs: Sequence[Fraction], sigma: Fraction) -> list[Fraction]:
    """Ascending coefficients of ``P(w - sigma)``: Hurwitz iff every root has
    ``Re s < -sigma``."""
    n = len(coeffs) - 1
    return [
        sum((comb(k, j) * coeffs[k] * (-sigma) ** (k - j) for k in range(j, n + 1)), _ZERO)
        for j in range(n + 1)
    ]


def _poly_mul(a: Sequence, b: Sequence) -> list:
    out = [0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return out


def disc_map(coeffs: Sequence[Fraction], radius: Fraction) -> list[int]:
    """Ascending coefficients, up to a positive factor, of ``(1 - w)**n P(R (1 + w) /
    (1 - w))``: Hurwitz iff every root has ``|s| < R`` (the Moebius map of the disc onto
    the left half plane).  In integers: ``R = r / d`` and ``P`` scaled to integers."""
    n = len(coeffs) - 1
    a = _integers(coeffs)
    r, d = radius.numerator, radius.denominator
    plus = [[1]]
    for _ in range(n):
        plus.append(_poly_mul(plus[-1], [1, 1]))
    minus = [[1]]
    for _ in range(n):
        minus.append(_poly_mul(minus[-1], [1, -1]))
    out = [0] * (n + 1)
    for k, ak in enumerate(a):
        if ak:
            scale = ak * r**k * d ** (n - k)
            for j, x in enumerate(_poly_mul(plus[k], minus[n - k])):
                out[j] += scale * x
    return out


def _gmul(a: Gaussian, b: Gaussian) -> Gaussian:
    return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


def gauss_poly_mul(a: Sequence[Gaussian], b: Sequence[Gaussian]) -> list[Gaussian]:
    """Product of two polynomials with complex rational (or integer) coefficients."""
    re = [0] * (len(a) + len(b) - 1)
    im = list(re)
    for i, (ar, ai) in enumerate(a):
        if not (ar or ai):
            continue
        for j, (br, bi) in enumerate(b):
            re[i + j] += ar * br - ai * bi
            im[i + j] += ar * bi + ai * br
    return list(zip(re, im))


def sector_map(coeffs: Sequence[Fraction], cos: Fraction, sin: Fraction) -> list[int]:
    """Real ascending coefficients, up to a positive factor, of ``Q(w) conj(Q)(w)``,
    ``Q(w) = P(w (sin - j cos))``, for a rational point ``(cos, sin)`` of the unit circle at
    the angle ``theta``: Hurwitz iff every root of ``P`` has ``|arg(-s)| < theta`` (the
    roots of ``Q`` are those of ``P`` turned by ``pi/2 - theta``, those of its conjugate
    by ``theta - pi/2``).  In Gaussian integers: ``sin - j cos = (g_r + j g_i) / d``."""
    n = len(coeffs) - 1
    a = _integers(coeffs)
    d = math.lcm(cos.denominator, sin.denominator)
    g = (int(sin * d), -int(cos * d))
    q: list[tuple[int, int]] = []
    power = (1, 0)
    for k, ak in enumerate(a):
        scale = ak * d ** (n - k)  # times d**n: Gaussian integers
        q.append((scale * power[0], scale * power[1]))
        power = _gmul(power, g)
    out = [0] * (2 * n + 1)
    for i, (xr, xi) in enumerate(q):
        for j, (yr, yi) in enumerate(q):
            out[i + j] += xr * yr + xi * yi  # Re(q_i conj(q_j))
    return out


def _prem(a: list[int], b: list[int]) -> list[int]:
    """A positive multiple of the remainder of ``a`` by ``b`` (descending integer
    coefficients, ``b[0] != 0``): pseudo-division by ``|b[0]|``, so signs are kept."""
    r = list(a)
    lead, sign = abs(b[0]), (1 if b[0] > 0 else -1)
    while len(r) >= len(b):
        f = r[0] * sign
        r = [lead * x - f * y for x, y in zip(r[1:], b[1:])] + [lead * x for x in r[len(b) :]]
        r = _trim(r)
    return r


def _trim(p: list) -> list:
    k = 0
    while k < len(p) and p[k] == 0:
        k += 1
    return p[k:]


def _sign_left_of_one(p: list[int]) -> int:
    """Sign of a non-zero polynomial (descending) just left of 1: of its first non-zero
    derivative at 1, times ``(-1)**order``."""
    d = list(p)
    order = 0
    while d:
        value = sum(d)
        if value:
            return (1 if value > 0 else -1) * (-1) ** order
        m = len(d) - 1
        d = [c * (m - i) for i, c in enumerate(d[:-1])]
        order += 1
    return 0


def _sign_changes(values: Sequence[int]) -> int:
    signs = [v > 0 for v in values if v != 0]
    return sum(1 for x, y in zip(signs, signs[1:]) if x != y)


def _hyperbola_boundary(a: list[int], sigma: Fraction, b: Fraction) -> tuple[list, list]:
    """``R`` and ``I`` (ascending in ``v = u**2``, integers up to a common positive
    factor) of ``G(u) = (1 - u^2)^n P(s(u)) = R(u^2) + j u I(u^2)``."""
    n = len(a) - 1
    d = math.lcm(sigma.denominator, b.denominator)
    sg, bb = int(sigma * d), int(b * d)
    num = [(-sg, 0), (0, 2 * bb), (-sg, 0)]  # d N(u)
    den = [(d, 0), (0, 0), (-d, 0)]  # d D(u)
    num_pow = [[(1, 0)]]
    den_pow = [[(1, 0)]]
    for _ in range(n):
        num_pow.append(gauss_poly_mul(num_pow[-1], num))
        den_pow.append(gauss_poly_mul(den_pow[-1], den))
    g = [[0, 0] for _ in range(2 * n + 1)]
    for k, ak in enumerate(a):
        if ak:
            for j, (x, y) in enumerate(gauss_poly_mul(num_pow[k], den_pow[n - k])):
                g[j][0] += ak * x
                g[j][1] += ak * y
    r = [g[2 * m][0] for m in range(n + 1)]
    i = [g[2 * m + 1][1] for m in range(n)]
    return r, i


def hyperbola_inside(coeffs: Sequence[Fraction], sigma: Fraction, b: Fraction) -> bool | None:
    """Every root of ``P`` left of the hyperbola branch ``x^2/sigma^2 - y^2/b^2 = 1``,
    ``x < 0``?  Exact, by Sturm's theorem on the mapped boundary polynomial.

    The upper branch is ``s(u) = (-sigma (1 + u^2) + 2 j b u) / (1 - u^2)``, ``u`` in
    ``[0, 1)``; ``G(u) = (1 - u^2)^n P(s(u)) = R(u^2) + j u I(u^2)``.  All ``n`` roots lie
    inside iff ``P(-sigma) > 0``, ``I(0) > 0`` (with ``a_n > 0``), ``G`` has no zero on
    the branch and its argument grows by ``n (pi - theta)`` from ``u = 0`` to ``1``
    (``tan theta = b / sigma``; the arc at infinity adds ``2 n theta``); the growth is
    read off the Cauchy index of ``R / I`` on ``(0, 1)``, which the remainder sequence of
    ``I, R`` counts (Sturm's theorem; F. R. Gantmacher, *The Theory of Matrices* II,
    Ch. XV, Sec. 2).  The sequence is a primitive pseudo-remainder sequence in integers
    with positive factors only, so its signs are those of Sturm's.  ``None`` when the
    count is undecided (``R`` and ``I`` share a factor, or ``n (pi - theta) / pi`` is too
    close to a multiple of 1/2 to be decided in interval arithmetic): no proof either way.
    """
    n = len(coeffs) - 1
    a = _integers(coeffs)
    if a[n] == 0:
        return False
    if a[n] < 0:
        a = [-x for x in a]
    r, i = _hyperbola_boundary(a, sigma, b)
    if not (r[0] > 0 and i and i[0] > 0):
        return False
    seq = [_primitive(_trim(i[::-1])), _primitive(_trim(r[::-1]))]
    while len(seq[-1]) > 1:
        rem = _prem(seq[-2], seq[-1])
        if not rem:
            return None  # a common factor of R and I: no count without more work
        seq.append(_primitive([-x for x in rem]))
    at0 = [f[-1] for f in seq]
    at1 = [_sign_left_of_one(f) for f in seq]
    with precision():
        angle = iv.atan2(interval(b), interval(sigma))
        x = bounds(n * (1 - angle / iv.pi))
    whole = math.floor(x[0])
    half = Fraction(1, 2)
    if math.floor(x[1]) != whole or (x[0] - whole < half) != (x[1] - whole < half):
        return None
    expected = whole
    if at1[0] != (-1) ** whole:  # I arrives at u = 1 from the other side: one crossing more
        expected += -1 if x[1] - whole < half else 1
    return _sign_changes(at0) - _sign_changes(at1) == expected


def _rational(value: sp.Expr) -> Fraction | None:
    """A SymPy number as a Fraction, or ``None`` if it is not rational (``pi``, ``sqrt(2)``).
    A SymPy Float is the binary rational it holds."""
    if value.is_Rational:
        return Fraction(int(value.p), int(value.q))
    if value.is_Float:
        r = sp.Rational(value)
        return Fraction(int(r.p), int(r.q))
    return None


class ExactFamily:
    """The coefficients ``a_k(q)`` of a family as exact polynomials in the parameters.

    ``terms[k]`` lists ``(exponents, coefficient)`` with rational coefficients; built by
    :meth:`of`, which returns ``None`` when some coefficient is not a polynomial in the
    parameters with rational coefficients (then only interval enclosures certify it).
    """

    def __init__(self, terms: list[list[tuple[tuple[int, ...], Fraction]]], dim: int):
        self.terms = terms
        self.dim = dim

    @classmethod
    def of(cls, coeffs: Sequence[sp.Expr], symbols: Sequence[sp.Symbol]) -> ExactFamily | None:
        """The exact form of SymPy coefficients in ``symbols`` (``None`` if not rational
        polynomials)."""
        terms = []
        for c in coeffs:
            c = sp.expand(as_sympy(c))
            if symbols and c.free_symbols:
                if not c.is_polynomial(*symbols):
                    return None
                pairs = sp.Poly(c, *symbols).terms()
            else:
                pairs = [((0,) * len(symbols), c)]
            row = []
            for monom, value in pairs:
                r = _rational(value)
                if r is None:
                    return None
                if r:
                    row.append((tuple(int(e) for e in monom), r))
            terms.append(row)
        return cls(terms, len(symbols))

    @property
    def degree(self) -> int:
        return len(self.terms) - 1

    def at(self, q: Sequence[Fraction]) -> list[Fraction]:
        """Exact coefficients (ascending powers of ``s``) at a rational parameter point."""
        out = []
        for row in self.terms:
            total = _ZERO
            for monom, c in row:
                term = c
                for x, e in zip(q, monom):
                    if e:
                        term *= x**e
                total += term
            out.append(total)
        return out


def _down(x: Fraction) -> float:
    """The largest float ``<= x``."""
    f = float(x)
    return math.nextafter(f, -math.inf) if Fraction(f) > x else f


def _up(x: Fraction) -> float:
    """The smallest float ``>= x``."""
    f = float(x)
    return math.nextafter(f, math.inf) if Fraction(f) < x else f


def outward_box(lo: Sequence[float], hi: Sequence[float], k: float) -> tuple[list, list]:
    """Float bounds of the box ``[lo, hi]`` scaled by ``k`` about its centre, rounded
    outwards: the float box contains the exact scaled box, so a proof for it is a proof
    for the scaling ``k`` itself."""
    kk = Fraction(k)
    out_lo, out_hi = [], []
    for a, b in zip(lo, hi):
        a, b = Fraction(a), Fraction(b)
        c, h = (a + b) / 2, (b - a) / 2
        out_lo.append(_down(c - kk * h))
        out_hi.append(_up(c + kk * h))
    return out_lo, out_hi


def scale_up(lo: Sequence[float], hi: Sequence[float], q: Sequence[float]) -> float:
    """The smallest scaling about the centre whose box contains ``q`` (infinity norm),
    computed exactly and rounded up to a float (``inf`` if ``q`` leaves a fixed
    parameter)."""
    k = _ZERO
    for a, b, x in zip(lo, hi, q):
        a, b, x = Fraction(a), Fraction(b), Fraction(x)
        c, h = (a + b) / 2, (b - a) / 2
        if h == 0:
            if x != c:
                return math.inf
            continue
        k = max(k, abs(x - c) / h)
    return _up(k)
