"""Certified witnesses: parameter points whose polynomial provably is not Gamma-stable.

Theory and sources: docs/THEORY.md §13.9.

``numpy.roots`` proposes a root outside Gamma; the proof does not trust it.  The candidate
is polished by Newton's method in 200-bit arithmetic, and the Newton inclusion disc
``|s - z| <= n |p(z)| / |p'(z)|``, which holds a root
(:func:`~mbd.analysis.root_inclusion.newton_disc`), is enclosed in interval arithmetic
with the coefficients at the witness taken exactly (rational polynomial families) or
enclosed (any other family); the witness stands only if the whole disc lies outside
Gamma (:meth:`~mbd.analysis.regions.Region.disc_outside`).  No margin of
``numpy.roots``' error is assumed anywhere.

A point where the leading coefficient is exactly ``0`` is a witness too: the polynomial
of nominal degree ``n`` has a root at infinity, which is not in Gamma (Barmish 1994,
Ch. 7: zero exclusion needs an invariant degree; a family whose degree drops inside the
box is not robustly Gamma-stable).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import mpmath
import numpy as np
import sympy as sp

from mbd.analysis.intervals import NotEnclosable, bounds, enclose, interval, precision
from mbd.analysis.polynomial import CharPoly
from mbd.analysis.regions import Region
from mbd.analysis.root_inclusion import newton_disc, polish

__all__ = ["DEGREE_DROP", "Witness", "certified_witness", "exact_degree_drops"]

#: ``Witness.kind`` of a point where the degree drops (a root at infinity).
DEGREE_DROP = "degree drop"
_CANDIDATES = 4
#: Largest degree of ``a_n`` in one parameter whose rational zeros are searched: the
#: factorisation over the rationals stays milliseconds there.
DROP_SEARCH_DEGREE = 8


@dataclass
class Witness:
    """A parameter point ``q`` whose polynomial is proved not Gamma-stable: ``root`` (a
    complex number within ``radius`` of a true root, the whole disc outside Gamma) for
    ``kind == "root"``, ``None`` for a :data:`DEGREE_DROP`."""

    q: np.ndarray
    root: complex | None
    kind: str = "root"
    radius: float = 0.0


def _coefficient_intervals(poly: CharPoly, q: np.ndarray) -> list | None:
    """Enclosures of the coefficients at ``q`` (exact rationals where the family is a
    rational polynomial), or ``None`` if some coefficient has no enclosure there."""
    point = [Fraction(float(x)) for x in q]
    if poly.exact is not None:
        return [interval(c) for c in poly.exact.at(point)]
    env = {x: interval(v) for x, v in zip(poly.symbols, point)}
    try:
        return [enclose(c, env) for c in poly.coeffs]
    except NotEnclosable:
        return None


def certified_witness(poly: CharPoly, region: Region, q: np.ndarray) -> Witness | None:
    """A :class:`Witness` at ``q`` if ``P(., q)`` is proved not Gamma-stable (a root in a
    disc outside Gamma, or the degree dropping), else ``None``."""
    q = np.asarray(q, dtype=float).reshape(-1)
    a = poly.coefficients(q[None])[0]
    if not np.all(np.isfinite(a)):
        return None
    with precision():
        coeffs = _coefficient_intervals(poly, q)
        if coeffs is None:
            return None
        lead = bounds(coeffs[-1])
        if lead == (0, 0):
            return Witness(q.copy(), None, DEGREE_DROP)
        if a[-1] == 0:
            return None
        r = np.roots(a[::-1])
        m = region.margin(r)
        mids = [mpmath.mpf(c.mid._mpi_[0]) for c in coeffs]
        for k in np.argsort(m)[:_CANDIDATES]:
            if not m[k] < 0:
                break
            z = polish(mids, complex(r[k]))
            disc = newton_disc(coeffs, z)
            if disc is not None and region.disc_outside(*disc):
                return Witness(q.copy(), complex(z), radius=float(disc[2]))
    return None


def exact_degree_drops(
    poly: CharPoly, lo: Sequence[float], hi: Sequence[float]
) -> tuple[list[np.ndarray], list[dict[int, Fraction]]]:
    """Points of the box ``[lo, hi]`` where the leading coefficient vanishes exactly, on
    the lines through the centre parallel to the axes (for one parameter: all of them).

    ``a_n`` restricted to such a line is a polynomial with rational coefficients in one
    parameter; its rational zeros are the linear factors of its factorisation over the
    rationals (degree up to :data:`DROP_SEARCH_DEGREE`).  A zero where ``a_n`` only
    touches 0 is missed by every sign change and, off the grid, by every sample, yet the
    degree drops there.  Returns the points that floats hold exactly (each a
    :data:`DEGREE_DROP` witness for :func:`certified_witness`) and, as ``{index:
    value}``, the rational zeros in the box that no float holds (no witness can name
    them).
    """
    if poly.exact is None:
        return [], []
    centre = [(Fraction(a) + Fraction(b)) / 2 for a, b in zip(lo, hi)]
    centre_f = np.array([float(x) for x in centre])
    if any(Fraction(x) != c for x, c in zip(centre_f, centre)):
        return [], []  # a centre that is not a float: no witness on its lines either
    x = sp.Symbol("x")
    points, elsewhere = [], []
    for i in range(len(centre)):
        by_power: dict[int, Fraction] = {}
        for monom, value in poly.exact.terms[-1]:
            term = value
            for j, e in enumerate(monom):
                if j != i and e:
                    term *= centre[j] ** e
            by_power[monom[i]] = by_power.get(monom[i], Fraction(0)) + term
        degree = max((k for k, v in by_power.items() if v), default=0)
        if not 0 < degree <= DROP_SEARCH_DEGREE:
            continue
        line = sp.Poly(
            [
                sp.Rational(c.numerator, c.denominator)
                for c in (by_power.get(k, Fraction(0)) for k in range(degree, -1, -1))
            ],
            x,
        )
        for root in line.ground_roots():
            r = Fraction(int(root.p), int(root.q))
            if not Fraction(lo[i]) <= r <= Fraction(hi[i]):
                continue
            if Fraction(float(r)) == r:
                q = centre_f.copy()
                q[i] = float(r)
                points.append(q)
            else:
                elsewhere.append({i: r})
    return points, elsewhere
