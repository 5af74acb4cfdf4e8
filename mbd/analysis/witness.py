"""Certified witnesses: parameter points whose polynomial provably is not Gamma-stable.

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

from dataclasses import dataclass
from fractions import Fraction

import mpmath
import numpy as np

from mbd.analysis.intervals import NotEnclosable, bounds, enclose, interval, precision
from mbd.analysis.polynomial import CharPoly
from mbd.analysis.regions import Region
from mbd.analysis.root_inclusion import newton_disc, polish

__all__ = ["DEGREE_DROP", "Witness", "certified_witness"]

#: ``Witness.kind`` of a point where the degree drops (a root at infinity).
DEGREE_DROP = "degree drop"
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
