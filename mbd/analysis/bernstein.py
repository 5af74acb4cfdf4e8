"""Tensor-product Bernstein forms: range enclosures of polynomials on boxes.

Theory and sources: docs/THEORY.md §13.5.

A polynomial of degree ``d_i`` in each variable ``x_i`` on the unit box is written as
``f(x) = sum_I b_I B_I(x)`` with ``B_I(x) = prod_i C(d_i, I_i) x_i**I_i (1 - x_i)**(d_i - I_i)``.
The basis functions are non-negative and sum to one, so every value of ``f`` on the box is
a convex combination of the coefficients ``b_I``: their range (real ``f``) or their convex
hull (complex ``f``) encloses the range of ``f`` (the *range enclosure property*).  Halving
the box along one axis (de Casteljau's algorithm) gives the coefficients on both halves;
under repeated subdivision the coefficients converge to the values quadratically in the
width, so the enclosure tightens as fast as the boxes shrink.

References: R. T. Farouki and V. T. Rajan, "On the numerical condition of polynomials in
Bernstein form", *Computer Aided Geometric Design* 4 (1987) 191-216 (conversion and
subdivision); J. Garloff, "Convergent bounds for the range of multivariate polynomials",
*Interval Mathematics 1985*, LNCS 212, 37-56 (range enclosure and its quadratic
convergence under subdivision).
"""

from __future__ import annotations

import math
from functools import lru_cache
from math import comb

import numpy as np

__all__ = [
    "bernstein_from_monomial",
    "bernstein_from_values",
    "separating_directions",
    "split_axis",
    "split_half",
]

#: Share of the first differences in :func:`split_axis`'s score.
_SPREAD = 0.1


def bernstein_from_monomial(m: np.ndarray) -> np.ndarray:
    """Bernstein coefficients on ``[0, 1]`` of ``sum_i m[..., i] t**i`` (last axis).

    Examples
    --------
    >>> bernstein_from_monomial(np.array([0.0, 0.0, 1.0]))  # t**2
    array([0., 0., 1.])
    """
    m = np.asarray(m)
    d = m.shape[-1] - 1
    conv = np.zeros((d + 1, d + 1))
    for j in range(d + 1):
        for i in range(j + 1):
            conv[i, j] = comb(j, i) / comb(d, i)
    return m @ conv


@lru_cache(maxsize=64)
def _values_to_bernstein(d: int) -> np.ndarray:
    """Inverse of the Bernstein–Vandermonde matrix at the equispaced points ``i / d``."""
    if d == 0:
        return np.ones((1, 1))
    x = np.arange(d + 1) / d
    v = np.array([[comb(d, j) * xi**j * (1 - xi) ** (d - j) for j in range(d + 1)] for xi in x])
    return np.linalg.inv(v)


def bernstein_from_values(
    values: np.ndarray, degrees: tuple[int, ...], first: int = 0
) -> np.ndarray:
    """Bernstein coefficients on the unit box from values on the equispaced tensor grid.

    ``values`` has axes ``first .. first + m - 1`` of lengths ``degrees[i] + 1`` holding the
    polynomial at the grid points ``(I_1 / d_1, .., I_m / d_m)``; the result has the same
    shape.  Degree 1 axes (multilinear dependence) are unchanged: their coefficients are
    the values at the vertices.
    """
    out = np.asarray(values)
    for i, d in enumerate(degrees):
        if d <= 1:
            continue
        inv = _values_to_bernstein(d)
        out = np.moveaxis(np.tensordot(out, inv, axes=([first + i], [1])), -1, first + i)
    return out


def split_half(coeffs: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients on the lower and upper half of the box halved along ``axis``.

    de Casteljau's algorithm at 1/2: every step is a mean of neighbours, so it is
    numerically stable (Farouki and Rajan 1987).
    """
    x = np.moveaxis(coeffs, axis, -1)
    d = x.shape[-1] - 1
    lower = np.empty_like(x)
    upper = np.empty_like(x)
    cur = x
    lower[..., 0] = cur[..., 0]
    upper[..., d] = cur[..., d]
    for r in range(1, d + 1):
        cur = 0.5 * (cur[..., :-1] + cur[..., 1:])
        lower[..., r] = cur[..., 0]
        upper[..., d - r] = cur[..., -1]
    return np.moveaxis(lower, -1, axis), np.moveaxis(upper, -1, axis)


def separating_directions(b: np.ndarray, tol: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of complex ``b`` (shape ``(B, K)``): is ``0`` outside the convex hull of the
    row by more than ``tol``, and the unit normal ``u`` of a line through 0 with the row on
    its positive side (``Re(conj(u) b) > 0``)?  The points lie in an open half plane
    through 0 iff their arguments leave a gap wider than ``pi``; ``u`` bisects the largest
    gap, turned by ``pi``."""
    ang = np.sort(np.angle(b), axis=1)
    gaps = np.diff(ang, axis=1, append=ang[:, :1] + 2 * math.pi)
    j = np.argmax(gaps, axis=1)
    rows = np.arange(b.shape[0])
    u = np.exp(1j * (ang[rows, j] + 0.5 * gaps[rows, j] + math.pi))
    sep = np.min(np.real(np.conj(u)[:, None] * b), axis=1)
    return (gaps[rows, j] > math.pi) & (sep > tol), u


def split_axis(b: np.ndarray) -> np.ndarray:
    """Per cell (``b`` of shape ``(B, D + 1, d_1 + 1, ..)``): the axis to halve, the one
    whose Bernstein coefficients are the most curved (second differences) or twisted
    (mixed differences) -- the part of the hull that is not the value set."""
    nb, dims = b.shape[0], b.ndim - 1
    score = np.zeros((nb, dims))
    first = [np.diff(b, axis=a + 1) for a in range(dims)]
    for a in range(dims):
        if b.shape[a + 1] > 1:
            # a small share of the spread, so that an axis along which the family is
            # affine (exact polygons, no curvature) is still halved once the others are fine
            score[:, a] += _SPREAD * np.abs(first[a]).reshape(nb, -1).max(1)
        if b.shape[a + 1] > 2:
            score[:, a] += np.abs(np.diff(first[a], axis=a + 1)).reshape(nb, -1).max(1)
        for c in range(a + 1, dims):
            if b.shape[a + 1] > 1 and b.shape[c + 1] > 1:
                mix = np.abs(np.diff(first[a], axis=c + 1)).reshape(nb, -1).max(1)
                score[:, a] += mix
                score[:, c] += mix
    return np.argmax(score, axis=1)
