"""Exact verification of a zero-exclusion cover, cell by cell, in integer arithmetic.

Theory and sources: docs/THEORY.md §13.9.

The branch and bound of :mod:`mbd.analysis.certificate` searches in floating point.  It
ends with a cover of ``[0, 1] x [0, 1]**m`` (the boundary parameter ``t`` and the box in
unit coordinates) by dyadic cells, each with a direction ``u`` such that the float
Bernstein coefficients of ``G(t, q)`` on the cell lie on the positive side of the line
``Re(conj(u) z) = 0``.  A float test is a search, not a proof; here every cell is decided
again without rounding:

- the coefficients of the family are polynomials with rational coefficients
  (:class:`~mbd.analysis.exact.ExactFamily`), the box is the rationals of its float
  bounds and the boundary curve has rational coefficients
  (:meth:`~mbd.analysis.regions.Region.rational_boundary`), so the tensor Bernstein
  coefficients of ``G`` on the whole box are complex rationals -- integers once scaled by
  their common denominator;
- the coefficients on a dyadic cell follow from those on ``[0, 1]`` by one integer matrix
  per axis: on ``[a, b]`` the ``i``-th coefficient is the blossom of ``G`` at ``a`` repeated
  ``d - i`` times and ``b`` repeated ``i`` times, ``b'_i = sum_k b_k sum_l
  B^(d-i)_(k-l)(a) B^i_l(b)`` (L. Ramshaw, "Blossoms are polar forms", *Computer Aided
  Geometric Design* 6 (1989) 323-358; Farouki and Rajan 1987), and for
  ``[j / 2**L, (j + 1) / 2**L]`` times ``2**(L d)`` it has integer entries; a positive
  factor keeps every sign;
- the cell is excluded iff ``Re(conj(u) b) > 0`` for every coefficient ``b``, with the
  search's ``u`` taken as the rational it is: then every coefficient, so their convex hull,
  so every value of ``G`` on the cell lies in an open half plane that does not hold 0.

A cell that fails gets a fresh direction from its exact coefficients and is then halved
(along the search's heuristic axis) within a bounded number of cells; the proof stands
only if every cell passes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from fractions import Fraction
from functools import lru_cache, reduce
from math import comb

import numpy as np

from mbd.analysis.bernstein import separating_directions, split_axis
from mbd.analysis.exact import ExactFamily, gauss_poly_mul
from mbd.analysis.regions import RationalCurve

__all__ = ["ExactRootTensor", "apply_restriction", "curve_basis", "dyadic", "restriction"]

#: Finest dyadic level of a cell along one axis in the exact refinement.
_MAX_LEVEL = 64


def _bernstein(mono: Sequence[Fraction], d: int) -> list[Fraction]:
    """Bernstein coefficients of degree ``d`` on ``[0, 1]`` of ``sum_j mono[j] t**j``:
    ``b_i = sum_(j <= i) C(i, j) / C(d, j) mono[j]``."""
    m = list(mono) + [Fraction(0)] * (d + 1 - len(mono))
    return [
        sum((Fraction(comb(i, j), comb(d, j)) * m[j] for j in range(i + 1)), Fraction(0))
        for i in range(d + 1)
    ]


@lru_cache(maxsize=1 << 14)
def restriction(d: int, level: int, j: int) -> tuple[tuple[int, ...], ...]:
    """``2**(level d)`` times the matrix from Bernstein coefficients of degree ``d`` on
    ``[0, 1]`` to those on ``[j / 2**level, (j + 1) / 2**level]`` (integers)."""
    full = 1 << level
    a0, a1 = j, full - j  # a = a0 / full, 1 - a = a1 / full
    b0, b1 = j + 1, full - j - 1
    return tuple(
        tuple(
            sum(
                comb(d - i, k - l)
                * a0 ** (k - l)
                * a1 ** (d - i - k + l)
                * comb(i, l)
                * b0**l
                * b1 ** (i - l)
                for l in range(max(0, k - d + i), min(i, k) + 1)
            )
            for k in range(d + 1)
        )
        for i in range(d + 1)
    )


def apply_restriction(m: tuple[tuple[int, ...], ...], x: np.ndarray, axis: int) -> np.ndarray:
    """``m`` applied along ``axis`` of the integer array ``x``, as sums of scaled slices
    (object arrays: much cheaper than ``tensordot``, and the zeros of ``m`` are skipped)."""
    x = np.moveaxis(x, axis, 0)
    out = np.empty_like(x)
    for i, row in enumerate(m):
        acc = 0
        for k, c in enumerate(row):
            if c:
                acc = acc + c * x[k]
        out[i] = acc
    return np.moveaxis(out, 0, axis)


@lru_cache(maxsize=64)
def curve_basis(num: tuple, den: tuple, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Bernstein coefficients on ``[0, 1]`` of ``N**k D**(n - k)``, ``k = 0 .. n``, real
    and imaginary parts as integers with one common positive factor: ``(n + 1, r n + 1)``.

    In Gaussian integers throughout: ``N`` and ``D`` times their common denominator ``d``
    scale every ``N**k D**(n - k)`` by the same ``d**n``, and the Bernstein conversion
    ``b_i = sum_j C(i, j) / C(top, j) m_j`` times ``lcm_j C(top, j)`` has integer weights."""
    top = (max(len(num), len(den)) - 1) * n
    d = math.lcm(*(Fraction(x).denominator for z in num + den for x in z))
    gn = [(int(re * d), int(im * d)) for re, im in num]
    gd = [(int(re * d), int(im * d)) for re, im in den]
    num_pow, den_pow = [[(1, 0)]], [[(1, 0)]]
    for _ in range(n):
        num_pow.append(gauss_poly_mul(num_pow[-1], gn))
        den_pow.append(gauss_poly_mul(den_pow[-1], gd))
    scale = math.lcm(*(comb(top, j) for j in range(top + 1)))
    weights = [[comb(i, j) * (scale // comb(top, j)) for j in range(i + 1)] for i in range(top + 1)]
    w_re = np.empty((n + 1, top + 1), dtype=object)
    w_im = np.empty((n + 1, top + 1), dtype=object)
    for k in range(n + 1):
        mono = gauss_poly_mul(num_pow[k], den_pow[n - k])
        mono += [(0, 0)] * (top + 1 - len(mono))
        for i, row in enumerate(weights):
            w_re[k, i] = sum(c * mono[j][0] for j, c in enumerate(row))
            w_im[k, i] = sum(c * mono[j][1] for j, c in enumerate(row))
    return w_re, w_im


def dyadic(lo: float, hi: float) -> tuple[int, int]:
    """``(level, j)`` with ``[lo, hi] = [j / 2**level, (j + 1) / 2**level]``: a cell of
    the branch and bound (halvings of ``[0, 1]``, exact in binary)."""
    mantissa, exponent = math.frexp(hi - lo)
    level = 1 - exponent
    j = math.ldexp(lo, level)  # exact: a power-of-two scaling
    if mantissa != 0.5 or level < 0 or j != int(j):  # the search's cells are all dyadic
        raise ValueError(f"[{lo}, {hi}] is not a dyadic cell of [0, 1]")
    return level, int(j)


class ExactRootTensor:
    """The exact tensor Bernstein coefficients of ``G(t, q) = D(t)**n P(N(t) / D(t), q)``
    on ``[0, 1] x`` the box ``[lo, hi]`` (rationals), as two integer arrays (real and
    imaginary parts, one common positive scale), and the test of cells against them.

    ``degrees`` are the per-parameter Bernstein degrees (at least those of the family).
    """

    def __init__(
        self,
        family: ExactFamily,
        degrees: Sequence[int],
        lo: Sequence[Fraction],
        hi: Sequence[Fraction],
        curve: RationalCurve,
    ):
        n = family.degree
        shape = tuple(d + 1 for d in degrees)
        width = [b - a for a, b in zip(lo, hi)]
        vectors: dict[tuple[int, int], tuple[np.ndarray, int]] = {}

        def axis_vector(i: int, e: int) -> tuple[np.ndarray, int]:
            # (lo_i + w_i u)**e in Bernstein form of degree d_i on [0, 1]: integers and
            # their common denominator
            if (i, e) not in vectors:
                mono = [comb(e, j) * lo[i] ** (e - j) * width[i] ** j for j in range(e + 1)]
                b = _bernstein(mono, degrees[i])
                den = math.lcm(*(x.denominator for x in b))
                ints = np.array([x.numerator * (den // x.denominator) for x in b], dtype=object)
                vectors[i, e] = ints, den
            return vectors[i, e]

        # beta_k = sum of c * outer(axis vectors), over one common denominator
        products = []
        for k, row in enumerate(family.terms):
            for monom, c in row:
                parts = [axis_vector(i, e) for i, e in enumerate(monom)]
                den = c.denominator * math.prod(d for _, d in parts)
                products.append((k, c.numerator, den, [v for v, _ in parts]))
        common = math.lcm(1, *(den for _, _, den, _ in products))
        beta = np.zeros((n + 1,) + shape, dtype=object)
        one = np.array(1, dtype=object)
        for k, num_c, den, parts in products:
            beta[k] = beta[k] + num_c * (common // den) * reduce(np.multiply.outer, parts, one)
        w_re, w_im = curve_basis(tuple(curve[0]), tuple(curve[1]), n)
        self.re = np.tensordot(w_re, beta, axes=([0], [0]))
        self.im = np.tensordot(w_im, beta, axes=([0], [0]))
        self.degrees = (w_re.shape[1] - 1, *degrees)

    def _restrict(self, x: np.ndarray, levels: Sequence[int], js: Sequence[int]) -> np.ndarray:
        for axis, (level, j) in enumerate(zip(levels, js)):
            if level == 0:
                continue
            x = apply_restriction(restriction(self.degrees[axis], level, j), x, axis)
        return x

    def excludes(self, levels: Sequence[int], js: Sequence[int], u: complex) -> bool:
        """Do all coefficients on the cell lie strictly on the positive side of the line
        through 0 with normal ``u`` (a float, used as the exact rational it is)?"""
        ur, ui = Fraction(u.real), Fraction(u.imag)
        den = math.lcm(ur.denominator, ui.denominator)
        a, b = ur.numerator * (den // ur.denominator), ui.numerator * (den // ui.denominator)
        # Re(conj(u) z) = u_r Re z + u_i Im z: project first (linear), then restrict
        x = self._restrict(a * self.re + b * self.im, levels, js)
        return bool((x > 0).all())

    def _float_cell(self, levels, js) -> np.ndarray:
        """The exact complex coefficients on a cell, scaled into floating point (for a
        direction and a split axis: choices, not proofs)."""
        re, im = self._restrict(self.re, levels, js), self._restrict(self.im, levels, js)
        bits = max(
            max(abs(int(v)).bit_length() for v in re.flat),
            max(abs(int(v)).bit_length() for v in im.flat),
        )
        drop = max(0, bits - 1000)
        tofloat = np.frompyfunc(lambda v: float(v >> drop), 1, 1)
        return tofloat(re).astype(float) + 1j * tofloat(im).astype(float)

    def refine(self, levels: Sequence[int], js: Sequence[int], budget: int) -> tuple[bool, int]:
        """Exclude a cell that failed with the search's direction: a fresh direction from
        its exact coefficients, else halves, within ``budget`` cells.  Returns
        ``(excluded, cells used)``."""
        stack = [(tuple(levels), tuple(js))]
        used = 0
        while stack:
            lv, jj = stack.pop()
            used += 1
            if used > budget:
                return False, used
            b = self._float_cell(lv, jj)
            ok, u = separating_directions(b.reshape(1, -1), np.zeros(1))
            if ok[0] and self.excludes(lv, jj, complex(u[0])):
                continue
            axis = int(split_axis(b[None])[0])
            if lv[axis] >= _MAX_LEVEL:
                return False, used
            for half in (0, 1):
                nl, nj = list(lv), list(jj)
                nl[axis] += 1
                nj[axis] = 2 * jj[axis] + half
                stack.append((tuple(nl), tuple(nj)))
        return True, used
