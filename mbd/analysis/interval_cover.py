"""Zero exclusion for families without an exact form: interval enclosures of the coefficients.

Theory and sources: docs/THEORY.md §13.9.

When a coefficient is not a polynomial with rational coefficients (``sqrt(q)``, ``exp(q)``,
``pi q``) there are no exact Bernstein coefficients in ``q``.  On a cell ``C`` of the box
every coefficient is enclosed instead, ``a_k(q)`` in ``[l_k, u_k]`` for all ``q`` in ``C``
(:func:`~mbd.analysis.intervals.enclose`: outward rounding, endpoints exact rationals), so
for ``t`` in a cell ``[t0, t1]``

``G(t, q) = sum_k a_k(q) W_k(t)``, ``W_k = N**k D**(n - k)``,

lies in the set of ``sum_j B_j(t) sum_k a_k w_kj`` over ``a`` in the box of intervals,
``w_kj`` the exact Bernstein coefficients of ``W_k`` on the ``t`` cell
(:mod:`mbd.analysis.exact_cover`).  ``0`` is outside it when, for a direction ``u`` and
every ``j``, ``sum_k min(l_k c_kj, u_k c_kj) > 0`` with ``c_kj = Re(conj(u) w_kj)`` (each
``a_k`` ranges over its own interval, so the minimum separates) -- decided in exact
rational arithmetic.  This is the hull of an interval polynomial (Barmish 1994, Ch. 5)
on each cell: looser than a Bernstein hull, and its width shrinks only linearly with the
cell, so the branch and bound suits few parameters.

The Gamma-stable member that zero exclusion needs: the coefficients at the centre of the
box are enclosed in a tiny box ``B0`` of the same kind; ``0`` is excluded for all of
``B0`` along the boundary by the same test (cells in ``t`` only), and the rational
midpoint of ``B0`` is proved inside ``Gamma'`` exactly
(:meth:`~mbd.analysis.regions.Region.exact_inside`); ``B0`` is connected, so the true
centre polynomial is inside too.  Every decision is a proof: there is no float pass to
re-verify, only float choices (directions, which axis to halve).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction

import numpy as np

from mbd.analysis.bernstein import separating_directions
from mbd.analysis.certificate import ZeroExclusion, parts_of, probes
from mbd.analysis.exact_cover import apply_restriction, curve_basis, restriction
from mbd.analysis.intervals import NotEnclosable, bounds, enclose, interval, precision
from mbd.analysis.polynomial import CharPoly
from mbd.analysis.regions import Region
from mbd.analysis.witness import certified_witness

__all__ = ["IntervalFamily", "exclude_zero_intervals"]

#: Cells of the ``t``-only branch and bound that proves the centre's enclosure.
_CENTRE_CELLS = 512
_MAX_LEVEL = 60

Enclosure = list[tuple[Fraction, Fraction]]


class IntervalFamily:
    """Rigorous enclosures of the coefficients of ``poly`` on boxes of parameters."""

    def __init__(self, poly: CharPoly):
        self.poly = poly

    def enclosure(self, lo: Sequence[Fraction], hi: Sequence[Fraction]) -> Enclosure | None:
        """Exact rational bounds of every coefficient over the box ``[lo, hi]`` (``None``
        where some coefficient has no finite enclosure there)."""
        with precision():
            env = {x: interval(a, b) for x, a, b in zip(self.poly.symbols, lo, hi)}
            out = []
            for c in self.poly.coeffs:
                try:
                    b = bounds(enclose(c, env))
                except NotEnclosable:
                    return None
                if b is None:
                    return None
                out.append(b)
        return out

    def enclosable(self, q: Sequence[float]) -> bool:
        """Does every coefficient have a finite enclosure at the point ``q``?"""
        point = [Fraction(float(x)) for x in q]
        return self.enclosure(point, point) is not None


def _integers(enc: Enclosure) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower and upper ends of an enclosure as integers over one positive denominator
    (object arrays), and the mid-points as floats."""
    den = math.lcm(*(x.denominator for pair in enc for x in pair))
    low = np.array([a.numerator * (den // a.denominator) for a, _ in enc], dtype=object)
    high = np.array([b.numerator * (den // b.denominator) for _, b in enc], dtype=object)
    mid = np.array([float((a + b) / 2) for a, b in enc])
    return low, high, mid


def _excluded(enc: tuple[np.ndarray, ...], w: tuple[np.ndarray, ...]) -> bool:
    """Is 0 outside the hull of ``sum_k a_k w_kj`` over ``j`` and ``a`` in the enclosure
    (:func:`_integers`)?  A direction from the mid-points (a choice), then the exact test
    ``sum_k min(l_k c_kj, u_k c_kj) > 0`` for every ``j``."""
    low, high, mid = enc
    w_re, w_im, w_float = w
    ok, u = separating_directions((mid @ w_float)[None], np.zeros(1))
    if not ok[0]:
        return False
    ur, ui = Fraction(float(u[0].real)), Fraction(float(u[0].imag))
    den = math.lcm(ur.denominator, ui.denominator)
    c = (ur.numerator * (den // ur.denominator)) * w_re + (
        ui.numerator * (den // ui.denominator)
    ) * w_im
    worst = np.where(c > 0, low[:, None], high[:, None]) * c
    return bool((worst.sum(axis=0) > 0).all())


def _with_floats(w_re: np.ndarray, w_im: np.ndarray) -> tuple[np.ndarray, ...]:
    """The integer curve coefficients and a float copy scaled into range (for choices)."""
    bits = max(abs(int(v)).bit_length() for v in np.concatenate([w_re.flat, w_im.flat]))
    drop = max(0, bits - 1000)
    tofloat = np.frompyfunc(lambda v: float(v >> drop), 1, 1)
    return w_re, w_im, tofloat(w_re).astype(float) + 1j * tofloat(w_im).astype(float)


class _TCells:
    """The curve's coefficients on dyadic ``t`` cells, cached (every parameter cell meets
    the same few)."""

    def __init__(self, w_re: np.ndarray, w_im: np.ndarray):
        self.base = (w_re, w_im)
        self.cells: dict[tuple[int, int], tuple[np.ndarray, ...]] = {}

    def __call__(self, level: int, j: int) -> tuple[np.ndarray, ...]:
        if (level, j) not in self.cells:
            w_re, w_im = self.base
            if level:
                m = restriction(w_re.shape[1] - 1, level, j)
                w_re, w_im = apply_restriction(m, w_re, 1), apply_restriction(m, w_im, 1)
            self.cells[level, j] = _with_floats(w_re, w_im)
        return self.cells[level, j]


def _centre_member(
    family: IntervalFamily, region: Region, lo, hi, curves
) -> tuple[bool, int, str | None]:
    """Prove the true centre polynomial inside ``Gamma'`` (module docstring): ``(proved,
    cells, why not)``."""
    centre = [(a + b) / 2 for a, b in zip(lo, hi)]
    enc = family.enclosure(centre, centre)
    if enc is None:
        return False, 0, "the coefficients have no enclosure at the centre of the box"
    ints = _integers(enc)
    used = 0
    for cells in curves:
        stack = [(0, 0)]
        while stack:
            level, j = stack.pop()
            used += 1
            if _excluded(ints, cells(level, j)):
                continue
            if used > _CENTRE_CELLS or level >= _MAX_LEVEL:
                return False, used, "the enclosure of the centre's coefficients meets Gamma'"
            stack += [(level + 1, 2 * j), (level + 1, 2 * j + 1)]
    mid = [(a + b) / 2 for a, b in enc]
    if not region.exact_inside(mid):
        return False, used, "the centre of the box is not proved inside Gamma exactly"
    return True, used, None


def exclude_zero_intervals(
    family: IntervalFamily,
    region: Region,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    budget: int = 4000,
    scale: float = 1.0,
) -> ZeroExclusion:
    """Prove every ``P(., q)``, ``q`` in ``[lo, hi]`` (as exact rationals), Gamma-stable
    with interval enclosures, or find a certified witness, within ``budget`` cells.  The
    status is ``"proved"``, ``"witness"``, ``"budget"`` or ``"unverified"`` (the centre
    member could not be proved), as for :func:`~mbd.analysis.certificate.exclude_zero`."""
    poly = family.poly
    n = poly.degree
    lo_f, hi_f = np.asarray(lo, float), np.asarray(hi, float)
    lo_q = [Fraction(float(x)) for x in lo_f]
    width = [Fraction(float(b)) - a for a, b in zip(lo_q, hi_f)]
    m = len(lo_q)
    curves = [
        _TCells(*curve_basis(tuple(num), tuple(den), n))
        for part in parts_of(region)
        for num, den in part.rational_boundary(Fraction(scale))
    ]
    ok, used, why = _centre_member(
        family, region, lo_q, [a + w for a, w in zip(lo_q, width)], curves
    )
    if not ok:
        found = certified_witness(poly, region, (lo_f + hi_f) / 2)
        if found is not None:
            return ZeroExclusion("witness", used, found)
        return ZeroExclusion("unverified", used, notes=[why])
    enclosures: dict[tuple, tuple | None] = {}
    probed: set[tuple] = set()

    def enclosure(key):
        if key not in enclosures:
            a = [lo_q[i] + width[i] * Fraction(j, 1 << lv) for i, (lv, j) in enumerate(key)]
            b = [lo_q[i] + width[i] * Fraction(j + 1, 1 << lv) for i, (lv, j) in enumerate(key)]
            enc = family.enclosure(a, b)
            enclosures[key] = None if enc is None else _integers(enc)
        return enclosures[key]

    for cells in curves:
        # a cell: (t level, t index, ((level, index) per parameter))
        stack: list[tuple[int, int, tuple]] = [(0, 0, ((0, 0),) * m)]
        while stack:
            t_level, t_j, key = stack.pop()
            used += 1
            enc = enclosure(key)
            if enc is not None and _excluded(enc, cells(t_level, t_j)):
                continue
            if key not in probed:
                probed.add(key)
                c_lo = np.array([[j / 2.0**lv for lv, j in key]])
                c_hi = np.array([[(j + 1) / 2.0**lv for lv, j in key]])
                q = probes(lo_f, hi_f, c_lo, c_hi)
                for k in np.flatnonzero(~region.stable(poly.coefficients(q)))[:4]:
                    found = certified_witness(poly, region, q[k])
                    if found is not None:
                        return ZeroExclusion("witness", used, found)
            if used >= budget:
                return ZeroExclusion("budget", used)
            # halve a parameter while the enclosure is wide, else the frequency
            levels = [lv for lv, _ in key]
            if enc is None or (m and min(levels) <= t_level):
                i = int(np.argmin(levels)) if m else 0
                lv, j = key[i]
                if lv >= _MAX_LEVEL:
                    return ZeroExclusion("budget", used)
                for half in (0, 1):
                    child = list(key)
                    child[i] = (lv + 1, 2 * j + half)
                    stack.append((t_level, t_j, tuple(child)))
            else:
                if t_level >= _MAX_LEVEL:
                    return ZeroExclusion("budget", used)
                stack += [(t_level + 1, 2 * t_j, key), (t_level + 1, 2 * t_j + 1, key)]
    return ZeroExclusion("proved", used, exact_cells=used)
