"""Rigorous root inclusions: discs that provably hold roots of a polynomial.

Theory and sources: docs/THEORY.md §13.9.

Two classical results, evaluated in interval arithmetic (:mod:`mbd.analysis.intervals`)
around approximations that floating point proposes (``numpy.roots``, then Newton's or
Weierstrass' iteration in 200-bit arithmetic):

- the Newton inclusion disc: for a polynomial ``p`` of degree ``n`` and any ``z`` with
  ``p'(z) != 0``, some root lies in ``|s - z| <= n |p(z)| / |p'(z)|``, since
  ``p'/p = sum_i 1 / (z - r_i)`` (P. Henrici, *Applied and Computational Complex
  Analysis* I, Wiley 1974, Sec. 6.4) -- one root, for witnesses;
- Gerschgorin discs of the Weierstrass matrix: for distinct ``z_1 .. z_n`` and the
  Weierstrass corrections ``W_i = p(z_i) / (a_n prod_(j != i) (z_i - z_j))``, the matrix
  ``diag(z) - 1 W^T`` has the characteristic polynomial ``p / a_n`` (Lagrange
  interpolation at the ``z_i``), so by Gerschgorin's theorem on its columns every root
  lies in the union of the discs ``|s - (z_i - W_i)| <= (n - 1) |W_i|`` (S. Gerschgorin
  1931; R. A. Horn and C. R. Johnson, *Matrix Analysis*, Thm. 6.1.1; the Weierstrass
  matrix: C. Carstensen, *Numer. Math.* 59 (1991) 349-360) -- all roots, for proving a
  polynomial inside a region.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import mpmath
import numpy as np
from mpmath import iv

from mbd.analysis.intervals import Interval, bounds, interval, precision, to_fraction

__all__ = ["Disc", "all_roots_discs", "newton_disc", "polish"]

#: A disc ``(re, im, radius)`` of the complex plane with exact rational data.
Disc = tuple[Fraction, Fraction, Fraction]

_BITS = 200
_STEPS = 12  # Newton on one simple root: 16 to 200 bits in 4 steps
_SWEEPS = 16  # Weierstrass on all roots in 200 bits, from float-converged starts
_FLOAT_SWEEPS = 2000  # in doubles: clusters converge linearly for a while


def _horner(coeffs, z):
    """``p(z)`` and ``p'(z)`` for ascending ``coeffs`` (any arithmetic)."""
    p, dp = coeffs[-1] * 0, coeffs[-1] * 0
    for c in reversed(coeffs):
        dp = dp * z + p
        p = p * z + c
    return p, dp


def polish(coeffs: Sequence[mpmath.mpf], z: complex) -> mpmath.mpc:
    """Newton's method in 200 bits from ``z`` (a choice: the discs below are the proof)."""
    with mpmath.workprec(_BITS):
        zz = mpmath.mpc(z)
        for _ in range(_STEPS):
            p, dp = _horner(list(coeffs), zz)
            if dp == 0:
                break
            step = p / dp
            zz -= step
            if abs(step) <= mpmath.mpf(2) ** (-_BITS + 8) * (1 + abs(zz)):
                break
        return zz


def _point(z: mpmath.mpc) -> tuple[Fraction, Fraction, Interval]:
    re, im = to_fraction(z.real), to_fraction(z.imag)
    return re, im, iv.mpc(interval(re), interval(im))


def newton_disc(coeffs: Sequence[Interval], z: mpmath.mpc) -> Disc | None:
    """A disc around ``z`` holding a root of every polynomial whose coefficients lie in
    the intervals ``coeffs`` (ascending), or ``None`` if ``p'(z)`` may vanish.  Call inside
    :func:`~mbd.analysis.intervals.precision`."""
    re, im, zi = _point(z)
    p, dp = _horner([iv.mpc(c, 0) for c in coeffs], zi)
    size, slope = bounds(abs(p)), bounds(abs(dp))
    if size is None or slope is None or slope[0] <= 0:
        return None
    rho = bounds(interval(len(coeffs) - 1) * interval(size[1]) / interval(slope[0]))
    return None if rho is None else (re, im, rho[1])


def all_roots_discs(coeffs: Sequence[Fraction], refine: bool = False) -> list[Disc] | None:
    """Discs whose union holds every root of the polynomial with these exact rational
    coefficients (ascending, ``a_n != 0``): Gerschgorin discs of the Weierstrass matrix
    around approximations from Weierstrass' iteration in doubles (radii about ``1e-13``
    for simple roots) or, with ``refine``, then in 200 bits (about ``1e-40``; seconds at
    degree 40).  ``None`` if two approximations coincide (no discs)."""
    n = len(coeffs) - 1
    if n < 1 or coeffs[-1] == 0:
        return None
    a = np.array([float(c) for c in coeffs])
    if not np.all(np.isfinite(a)) or a[-1] == 0:
        return None
    z = [mpmath.mpc(complex(r)) for r in _float_weierstrass(a, np.roots(a[::-1]))]
    if refine:
        with mpmath.workprec(_BITS):
            mid = [mpmath.mpf(c.numerator) / c.denominator for c in coeffs]
            scale = 1 + max(abs(x) for x in z)
            for _ in range(_SWEEPS):  # Weierstrass (Durand-Kerner) in 200 bits
                w = _weierstrass(mid, z, mpmath)
                if w is None:
                    return None
                z = [zi - wi for zi, wi in zip(z, w)]
                if max(abs(x) for x in w) <= mpmath.mpf(2) ** (-_BITS + 60) * scale:
                    break
    with precision():
        points = [_point(x) for x in z]
        exact = [interval(c) for c in coeffs]
        w = _weierstrass([iv.mpc(c, 0) for c in exact], [p[2] for p in points], iv)
        if w is None:
            return None
        discs = []
        for (re, im, _), wi in zip(points, w):
            centre = iv.mpc(interval(re), interval(im)) - wi
            c_re, c_im = bounds(centre.real), bounds(centre.imag)
            size = bounds(abs(wi))
            if c_re is None or c_im is None or size is None:
                return None
            # the centre is an interval too: widen the radius by its half-widths
            slack = (c_re[1] - c_re[0]) + (c_im[1] - c_im[0])
            mid_re, mid_im = (c_re[0] + c_re[1]) / 2, (c_im[0] + c_im[1]) / 2
            discs.append((mid_re, mid_im, (n - 1) * size[1] + slack))
    return discs


def _float_weierstrass(a: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Weierstrass' iteration in doubles (vectorised), from ``z`` turned slightly off the
    real axis: symmetric starts keep real approximations real, and a pair of complex
    roots that ``numpy.roots`` returned as two real ones would never be reached."""
    n = len(z)
    z = z * (1 + 1e-3 * np.exp(2.39996j * np.arange(n)))  # golden-angle spiral
    off = ~np.eye(n, dtype=bool)
    best, stalled = np.inf, 0
    for _ in range(_FLOAT_SWEEPS):
        diff = z[:, None] - z[None, :]
        prod = a[-1] * np.prod(np.where(off, diff, 1.0), axis=1)
        if np.any(prod == 0) or not np.all(np.isfinite(prod)):
            break
        w = np.polyval(a[::-1], z) / prod
        z = z - w
        size = float(np.max(np.abs(w)))
        # stop at rounding level: when the corrections no longer halve
        stalled = stalled + 1 if size > 0.5 * best else 0
        best = min(best, size)
        if size <= 1e-14 * (1 + np.max(np.abs(z))) or stalled >= 20:
            break
    return z


def _weierstrass(coeffs, z, ctx):
    """Weierstrass corrections ``p(z_i) / (a_n prod_(j != i) (z_i - z_j))`` in the
    arithmetic of ``ctx`` (``mpmath`` or ``mpmath.iv``), ``None`` if a product vanishes."""
    lead = coeffs[-1]
    out = []
    for i, zi in enumerate(z):
        prod = lead
        for j, zj in enumerate(z):
            if j != i:
                prod = prod * (zi - zj)
        if ctx is mpmath and prod == 0:
            return None
        if ctx is iv:
            size = bounds(abs(prod))
            if size is None or size[0] <= 0:
                return None
        out.append(_horner(coeffs, zi)[0] / prod)
    return out
