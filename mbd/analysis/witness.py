"""Certified witnesses: parameter points whose polynomial provably is not Gamma-stable.

``numpy.roots`` proposes a root outside Gamma; the proof does not trust it.  For a
polynomial ``p`` of degree ``n`` and any point ``z`` with ``p'(z) != 0``, some root of
``p`` lies in the disc ``|s - z| <= n |p(z)| / |p'(z)|``: from ``p'/p = sum_i 1/(z - r_i)``,
``|p'(z)/p(z)| <= n / min_i |z - r_i|`` (the Newton inclusion disc; P. Henrici, *Applied
and Computational Complex Analysis* I, Wiley 1974, Sec. 6.4).  The candidate root is
polished by Newton's method in 200-bit arithmetic, ``p(z)`` and ``p'(z)`` are enclosed in
interval arithmetic (:mod:`mbd.analysis.intervals`) with the coefficients at the witness
taken exactly (rational polynomial families) or enclosed (any other family), and the
witness stands only if the whole disc lies outside Gamma
(:meth:`~mbd.analysis.regions.Region.disc_outside`).  No margin of ``numpy.roots``' error
is assumed anywhere.

A point where the leading coefficient is exactly ``0`` is a witness too: the polynomial
of nominal degree ``n`` has a root at infinity, which is not in Gamma (Barmish 1994,
Ch. 7: zero exclusion needs an invariant degree; a family whose degree drops inside the
box is not robustly Gamma-stable).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import mpmath
import numpy as np
from mpmath import iv

from mbd.analysis.intervals import (
    NotEnclosable,
    bounds,
    enclose,
    interval,
    precision,
    to_fraction,
)
from mbd.analysis.polynomial import CharPoly
from mbd.analysis.regions import Region

__all__ = ["DEGREE_DROP", "Witness", "certified_witness"]

#: ``Witness.kind`` of a point where the degree drops (a root at infinity).
DEGREE_DROP = "degree drop"
_NEWTON_BITS = 200
_NEWTON_STEPS = 12
_CANDIDATES = 4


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


def _horner(coeffs, z):
    """``p(z)`` and ``p'(z)`` for ascending ``coeffs`` (any arithmetic)."""
    p, dp = coeffs[-1] * 0, coeffs[-1] * 0
    for c in reversed(coeffs):
        dp = dp * z + p
        p = p * z + c
    return p, dp


def _polish(a: list, z: complex) -> mpmath.mpc:
    """Newton's method in ``_NEWTON_BITS`` bits from ``z``, on mid-point coefficients."""
    with mpmath.workprec(_NEWTON_BITS):
        zz = mpmath.mpc(z)
        for _ in range(_NEWTON_STEPS):
            p, dp = _horner(a, zz)
            if dp == 0:
                break
            step = p / dp
            zz -= step
            if abs(step) <= mpmath.mpf(2) ** (-_NEWTON_BITS + 8) * (1 + abs(zz)):
                break
        return zz


def _inclusion(coeffs: list, z: mpmath.mpc) -> tuple[Fraction, Fraction, Fraction] | None:
    """``(Re z, Im z, rho)``, exact, with a root of every polynomial whose coefficients
    lie in the intervals ``coeffs`` within ``rho`` of ``z`` (Newton inclusion disc)."""
    re, im = to_fraction(z.real), to_fraction(z.imag)
    zi = iv.mpc(interval(re), interval(im))
    cz = [iv.mpc(c, 0) for c in coeffs]
    p, dp = _horner(cz, zi)
    size, slope = bounds(abs(p)), bounds(abs(dp))
    if size is None or slope is None or slope[0] <= 0:
        return None
    n = len(coeffs) - 1
    rho = bounds(interval(n * size[1]) / interval(slope[0]))
    return None if rho is None else (re, im, rho[1])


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
            z = _polish(mids, complex(r[k]))
            disc = _inclusion(coeffs, z)
            if disc is not None and region.disc_outside(*disc):
                return Witness(q.copy(), complex(z), radius=float(disc[2]))
    return None
