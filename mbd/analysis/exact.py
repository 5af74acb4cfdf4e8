"""Exact rational arithmetic for the certificates: nothing here rounds.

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

__all__ = [
    "ExactFamily",
    "Gaussian",
    "disc_map",
    "gauss_poly_mul",
    "gauss_poly_pow",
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


def routh_exact(coeffs: Sequence[Fraction]) -> bool:
    """Hurwitz test of a real polynomial in exact rational arithmetic (ascending powers):
    the Routh array's first column is non-zero and of one sign (E. J. Routh, *A Treatise
    on the Stability of a Given State of Motion*, 1877).  A zero in the first column means
    a root on or right of the imaginary axis, so the answer is then ``False``.

    Examples
    --------
    >>> routh_exact([Fraction(1), Fraction(29, 2), Fraction(54), Fraction(39)])
    True
    """
    c = list(reversed(coeffs))
    if c[0] == 0:
        return False
    if c[0] < 0:
        c = [-x for x in c]
    prev, cur = c[0::2], c[1::2]
    while cur:
        if cur[0] <= 0:
            return False
        nxt = [
            prev[j + 1] - prev[0] / cur[0] * (cur[j + 1] if j + 1 < len(cur) else 0)
            for j in range(len(prev) - 1)
        ]
        prev, cur = cur, nxt
    return True


def shift(coeffs: Sequence[Fraction], sigma: Fraction) -> list[Fraction]:
    """Ascending coefficients of ``P(w - sigma)``: Hurwitz iff every root has
    ``Re s < -sigma``."""
    n = len(coeffs) - 1
    return [
        sum((comb(k, j) * coeffs[k] * (-sigma) ** (k - j) for k in range(j, n + 1)), _ZERO)
        for j in range(n + 1)
    ]


def _poly_mul(a: Sequence[Fraction], b: Sequence[Fraction]) -> list[Fraction]:
    out = [_ZERO] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return out


def disc_map(coeffs: Sequence[Fraction], radius: Fraction) -> list[Fraction]:
    """Ascending coefficients of ``(1 - w)**n P(R (1 + w) / (1 - w))``: Hurwitz iff every
    root has ``|s| < R`` (the Moebius map of the disc onto the left half plane)."""
    n = len(coeffs) - 1
    out = [_ZERO] * (n + 1)
    plus, minus = [Fraction(1), Fraction(1)], [Fraction(1), Fraction(-1)]
    for k, a in enumerate(coeffs):
        if not a:
            continue
        term = [a * radius**k]
        for _ in range(k):
            term = _poly_mul(term, plus)
        for _ in range(n - k):
            term = _poly_mul(term, minus)
        for j, x in enumerate(term):
            out[j] += x
    return out


def _gmul(a: Gaussian, b: Gaussian) -> Gaussian:
    return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


def gauss_poly_mul(a: Sequence[Gaussian], b: Sequence[Gaussian]) -> list[Gaussian]:
    """Product of two polynomials with complex rational coefficients (ascending)."""
    re = [_ZERO] * (len(a) + len(b) - 1)
    im = list(re)
    for i, (ar, ai) in enumerate(a):
        if not (ar or ai):
            continue
        for j, (br, bi) in enumerate(b):
            re[i + j] += ar * br - ai * bi
            im[i + j] += ar * bi + ai * br
    return list(zip(re, im))


def gauss_poly_pow(a: Sequence[Gaussian], k: int) -> list[Gaussian]:
    """``a**k`` for a polynomial with complex rational coefficients."""
    out: list[Gaussian] = [(Fraction(1), _ZERO)]
    for _ in range(k):
        out = gauss_poly_mul(out, a)
    return out


def sector_map(coeffs: Sequence[Fraction], cos: Fraction, sin: Fraction) -> list[Fraction]:
    """Real ascending coefficients of ``Q(w) conj(Q)(w)``, ``Q(w) = P(w (sin - j cos))``,
    for a rational point ``(cos, sin)`` of the unit circle at the angle ``theta``: Hurwitz
    iff every root of ``P`` has ``|arg(-s)| < theta`` (the roots of ``Q`` are those of
    ``P`` turned by ``pi/2 - theta``, those of its conjugate by ``theta - pi/2``)."""
    g: Gaussian = (sin, -cos)
    q: list[Gaussian] = []
    power: Gaussian = (Fraction(1), _ZERO)
    for a in coeffs:
        q.append((a * power[0], a * power[1]))
        power = _gmul(power, g)
    conj = [(x, -y) for x, y in q]
    return [re for re, _ in gauss_poly_mul(q, conj)]


def _rem(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    """Remainder of ``a`` by ``b`` (descending coefficients, ``b[0] != 0``), trimmed."""
    r = list(a)
    while len(r) >= len(b):
        f = r[0] / b[0]
        r = [x - f * y for x, y in zip(r[1:], b[1:])] + r[len(b) :]
    return _trim(r)


def _trim(p: list[Fraction]) -> list[Fraction]:
    k = 0
    while k < len(p) and p[k] == 0:
        k += 1
    return p[k:]


def _sign_left_of_one(p: list[Fraction]) -> int:
    """Sign of a non-zero polynomial (descending) just left of 1: of its first non-zero
    derivative at 1, times ``(-1)**order``."""
    d = list(p)
    order = 0
    while d:
        value = sum(d, _ZERO)
        if value:
            return (1 if value > 0 else -1) * (-1) ** order
        m = len(d) - 1
        d = [c * (m - i) for i, c in enumerate(d[:-1])]
        order += 1
    return 0


def _sign_changes(values: Sequence[Fraction | int]) -> int:
    signs = [v > 0 for v in values if v != 0]
    return sum(1 for x, y in zip(signs, signs[1:]) if x != y)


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
    Ch. XV, Sec. 2).  ``None`` when the count is undecided (``R`` and ``I`` share a
    factor, or ``n (pi - theta) / pi`` is too close to a multiple of 1/2 to be decided in
    interval arithmetic): no proof either way.
    """
    n = len(coeffs) - 1
    a = list(coeffs)
    if a[n] == 0:
        return False
    if a[n] < 0:
        a = [-x for x in a]
    num: list[Gaussian] = [(-sigma, _ZERO), (_ZERO, 2 * b), (-sigma, _ZERO)]
    den: list[Gaussian] = [(Fraction(1), _ZERO), (_ZERO, _ZERO), (Fraction(-1), _ZERO)]
    g = [(_ZERO, _ZERO)] * (2 * n + 1)
    for k, ak in enumerate(a):
        if not ak:
            continue
        term = gauss_poly_mul(gauss_poly_pow(num, k), gauss_poly_pow(den, n - k))
        g = [(x + ak * tr, y + ak * ti) for (x, y), (tr, ti) in zip(g, term)]
    r = [g[2 * m][0] for m in range(n + 1)]  # ascending in v = u^2
    i = [g[2 * m + 1][1] for m in range(n)]
    if not (r[0] > 0 and i and i[0] > 0):
        return False
    seq = [_trim(i[::-1]), _trim(r[::-1])]
    while len(seq[-1]) > 1:
        nxt = [-x for x in _rem(seq[-2], seq[-1])]
        if not nxt:
            return None  # a common factor of R and I: no count without more work
        seq.append(nxt)
    at0 = [f[-1] for f in seq]
    at1 = [_sign_left_of_one(f) for f in seq]
    with precision():
        angle = iv.atan2(interval(b), interval(sigma))
        x = bounds(n * (1 - angle / iv.pi))
    whole = math.floor(x[0])
    if math.floor(x[1]) != whole or (x[0] - whole < Fraction(1, 2)) != (
        x[1] - whole < Fraction(1, 2)
    ):
        return None
    if at1[0] == (-1) ** whole:
        expected = whole
    else:
        expected = whole - 1 if x[1] - whole < Fraction(1, 2) else whole + 1
    return _sign_changes(at0) - _sign_changes(at1) == expected


def _rational(value: sp.Expr) -> Fraction | None:
    """A SymPy number as a Fraction, or ``None`` if it is not rational (``pi``, ``sqrt(2)``).
    A SymPy Float is the binary rational it holds."""
    value = sp.sympify(value)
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
            c = sp.expand(c)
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
