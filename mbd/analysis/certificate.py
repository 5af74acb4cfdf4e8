"""Certified robust Gamma-stability on a box: zero exclusion with Bernstein value-set bounds.

Theory and sources: docs/THEORY.md §13.5.

Theorem (boundary crossing; zero exclusion).  Let ``P(s, q)`` have real coefficients
continuous in ``q`` on a connected box ``Q``, let ``P(., q0)`` be Gamma-stable for one
``q0`` in ``Q``, and let the degree be invariant on ``Q`` for an unbounded region.  Then
every ``P(., q)``, ``q`` in ``Q``, is Gamma-stable iff ``0`` is not in the value set
``{P(s, q) : q in Q}`` for every ``s`` on the boundary of Gamma.  (Frazer and Duncan 1929;
B. R. Barmish, *New Tools for Robustness of Linear Systems*, Macmillan 1994, Ch. 7, the
zero exclusion condition; S. P. Bhattacharyya, H. Chapellat, L. H. Keel, *Robust Control:
The Parametric Approach*, Prentice Hall 1995, Sec. 1.3, the boundary crossing theorem.)
By the symmetry of real polynomials the upper half of the boundary suffices, and an
intersection of regions is certified part by part (every root is in each part).

The test is made rigorous between frequencies and between parameter points by a
rational parametrisation ``s(t) = N(t) / D(t)``, ``t`` in ``[0, 1]``, of the boundary
of a region ``Gamma'`` inside Gamma with rational data
(:meth:`~mbd.analysis.regions.Region.rational_boundary`: ``Gamma' = Gamma`` except for
the sector and the hyperbola, whose irrational angle is replaced by a rational one within
``1e-15`` on the inner side); the point at infinity of an unbounded boundary is ``t = 1``,
where the cleared polynomial is ``a_n N(1)**n``:

``G(t, q) = D(t)**n P(N(t) / D(t), q) = sum_k a_k(q) N(t)**k D(t)**(n - k)``

is a complex polynomial in ``t`` and ``q`` with the zeros of ``P`` on the boundary.  In
tensor Bernstein form on a cell ``[t0, t1] x B`` every value of ``G`` is a convex
combination of the coefficients (:mod:`mbd.analysis.bernstein`), so if ``0`` lies outside
their convex hull then ``G`` has no zero on the whole cell: every frequency and every
parameter point of it, not a sample.  For affine dependence the Bernstein coefficients in
``q`` are the vertex images and their hull at fixed ``t`` is the value set itself (the
polytope of Barmish Ch. 8); for multilinear dependence the hull is the mapping theorem's
bound (Zadeh and Desoer 1963; Barmish Sec. 14.5); for polynomial dependence it is
Garloff's Bernstein enclosure.

Two passes.  The *search* runs in floating point: cells whose hull contains ``0`` (or
misses it by less than ``1e-14`` of the size of the terms, so that the second pass rarely
has work left) are halved along the axis whose coefficients are most curved or twisted,
until every cell is excluded, the polynomial at a probe of a cell is a certified witness
(:func:`~mbd.analysis.witness.certified_witness`), or the budget of cells runs out.  The
*proof* re-decides every cell of the final cover in exact rational arithmetic
(:mod:`mbd.analysis.exact_cover`; cells that fail are split again, a bounded number of
times) and proves the centre of the box ``Gamma'``-stable exactly
(:meth:`~mbd.analysis.regions.Region.exact_inside`): only then is the status
``"proved"``.  Families whose coefficients are not polynomials with rational coefficients
have no exact form; their covers stay ``"unverified"``.

``t`` = 0 is ``s = 0`` for the Hurwitz region (``a_0 != 0``) and ``t = 1`` is infinity
(``a_n != 0``): the real-root and infinite-root boundaries are part of the same test.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import numpy as np
import sympy as sp

from mbd.analysis.bernstein import (
    bernstein_from_monomial,
    bernstein_from_values,
    separating_directions,
    split_axis,
    split_half,
)
from mbd.analysis.exact_cover import ExactRootTensor, dyadic
from mbd.analysis.polynomial import CharPoly, NotAPolynomial
from mbd.analysis.regions import Intersection, Region
from mbd.analysis.witness import Witness, certified_witness

__all__ = [
    "BernsteinFamily",
    "Cover",
    "ZeroExclusion",
    "exclude_zero",
    "parts_of",
    "probes",
    "verify_cover",
]

#: Separation the search requires above the size of the terms, so that the exact pass
#: rarely meets a cell that float rounding let through.  A search tolerance, not a proof.
SEARCH_MARGIN = 1e-14
#: Cells the exact pass may add when it splits cells of the cover again.
REFINE_CELLS = 2048
_BATCH = 256
_MEMORY = 1 << 23  # complex numbers (128 MiB) per batch and for the pending cells


@dataclass
class Cover:
    """The search's cover of one box: per boundary piece ``(part, curve)`` of the region
    (indices into the parts and their :meth:`~mbd.analysis.regions.Region.rational_boundary`),
    the excluded cells in unit coordinates (``c_lo``, ``c_hi``, shape ``(K, 1 + m)``, ``t``
    first) and the directions that separate them from 0."""

    lo: np.ndarray
    hi: np.ndarray
    scale: float
    pieces: list[tuple[int, int, np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)

    @property
    def cells(self) -> int:
        return sum(len(p[2]) for p in self.pieces)


@dataclass
class ZeroExclusion:
    """Outcome of :func:`exclude_zero` on one box.

    ``status``:

    - ``"proved"``: 0 excluded on every cell in exact arithmetic and the centre proved
      inside Gamma: the box is robustly Gamma-stable;
    - ``"covered"``: the search excluded every cell, the exact pass was not run
      (``verify=False``; :func:`verify_cover` runs it later on ``cover``);
    - ``"unverified"``: the search excluded every cell but the exact pass did not confirm
      it (``notes`` say why): no verdict;
    - ``"witness"``: ``witness`` is a certified witness inside the box;
    - ``"budget"``: neither within ``cells`` cells.

    ``exact_cells`` counts the cells the exact pass decided.
    """

    status: str
    cells: int
    witness: Witness | None = None
    cover: Cover | None = None
    exact_cells: int = 0
    notes: list[str] = field(default_factory=list)


class BernsteinFamily:
    """A polynomial family prepared for Bernstein bounds: per-parameter degrees of the
    coefficients (``None`` when some coefficient is not polynomial in the parameters)."""

    def __init__(self, poly: CharPoly):
        self.poly = poly
        self.degrees = self._degrees(poly)
        self._magnitude = None
        if self.degrees is not None:
            # sum_alpha |c_alpha| |q|^alpha per coefficient: bounds the size of the terms
            # that float evaluation sums, so cancellation inside a_k(q) is accounted for
            syms = poly.symbols
            absolute = []
            for c in poly.coeffs:
                c = sp.expand(c)
                if syms and c.free_symbols:
                    terms = sp.Poly(c, *syms).terms()
                    absolute.append(
                        sum(
                            abs(float(v)) * sp.Mul(*[x**e for x, e in zip(syms, m)])
                            for m, v in terms
                        )
                    )
                else:
                    absolute.append(abs(float(c)))
            self._magnitude = sp.lambdify(syms, absolute, "numpy")

    def term_size(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Per coefficient, a bound of the terms summed when ``a_k`` is evaluated on the box
        (the absolute-value polynomial at the corner of largest ``|q|``)."""
        corner = np.maximum(np.abs(lo), np.abs(hi))
        return np.abs(np.array(self._magnitude(*corner), dtype=float).reshape(-1))

    @staticmethod
    def _degrees(poly: CharPoly) -> tuple[int, ...] | None:
        syms = poly.symbols
        if not syms:
            return ()
        deg = [0] * len(syms)
        for c in poly.coeffs:
            c = sp.expand(c)
            if not c.free_symbols:
                continue
            if not c.is_polynomial(*syms):
                return None
            p = sp.Poly(c, *syms)
            deg = [max(d, p.degree(x)) for d, x in zip(deg, syms)]
        return tuple(max(d, 1) for d in deg)

    @property
    def certifiable(self) -> bool:
        return self.degrees is not None

    def coefficient_tensor(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Bernstein coefficients of every ``a_k`` on the box: ``(n + 1, d_1 + 1, ..)``."""
        axes = [lo[i] + (hi[i] - lo[i]) * np.arange(d + 1) / d for i, d in enumerate(self.degrees)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(axes))
        vals = self.poly.coefficients(grid).T.reshape((-1,) + tuple(d + 1 for d in self.degrees))
        return bernstein_from_values(vals, self.degrees, first=1)

    @cached_property
    def _curves(self) -> dict:
        return {}

    def curve_basis(self, num: np.ndarray, den: np.ndarray) -> np.ndarray:
        """Bernstein coefficients on ``[0, 1]`` of ``N**k D**(n - k)``: ``(n + 1, r n + 1)``."""
        key = (num.tobytes(), den.tobytes())
        if key not in self._curves:
            n = self.poly.degree
            pp = np.polynomial.polynomial
            rows = [pp.polymul(pp.polypow(num, k), pp.polypow(den, n - k)) for k in range(n + 1)]
            width = max(len(r) for r in rows)
            mono = np.zeros((n + 1, width), complex)
            for k, r in enumerate(rows):
                mono[k, : len(r)] = r
            self._curves[key] = bernstein_from_monomial(mono)
        return self._curves[key]


def parts_of(region: Region) -> tuple[Region, ...]:
    """The regions whose boundaries are certified one by one (the parts of an
    intersection)."""
    return region.parts if isinstance(region, Intersection) else (region,)


def probes(lo: np.ndarray, hi: np.ndarray, c_lo: np.ndarray, c_hi: np.ndarray) -> np.ndarray:
    """Witness probes of failing cells: each parameter cell's centre and vertices (the
    unstable part of a scaled box beyond the margin often starts at a vertex), clipped to
    the box against rounding."""
    m = c_lo.shape[1]
    corners = np.array(np.meshgrid(*[[0.0, 1.0]] * m, indexing="ij")).reshape(m, -1).T
    rel = np.concatenate([np.full((1, m), 0.5), corners]) if m <= 8 else np.full((1, m), 0.5)
    pts = c_lo[:, None, :] + rel[None] * (c_hi - c_lo)[:, None, :]
    return np.clip(lo + pts.reshape(-1, m) * (hi - lo), lo, hi)


def exclude_zero(
    family: BernsteinFamily,
    region: Region,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    budget: int = 20000,
    scale: float = 1.0,
    verify: bool = True,
) -> ZeroExclusion:
    """Prove that every ``P(., q)``, ``q`` in the box ``[lo, hi]`` (the float bounds taken
    as the exact rationals they are), is Gamma-stable, or find a witness, within
    ``budget`` cells of the search.

    ``"proved"`` is a proof of robust Gamma-stability on the box (module docstring): the
    exact pass has re-decided the cover and the centre.  With ``verify=False`` the search
    ends at ``"covered"``; :func:`verify_cover` proves it later.  ``scale`` is the
    frequency placed at ``t = 1/2`` on unbounded boundary pieces.
    """
    if not family.certifiable:
        raise NotAPolynomial(
            f"{family.poly.name}: coefficients are not polynomial in the parameters"
        )
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    beta = family.coefficient_tensor(lo, hi)
    size = np.maximum(family.term_size(lo, hi), np.abs(beta).reshape(beta.shape[0], -1).max(axis=1))
    cover = Cover(lo.copy(), hi.copy(), float(scale))
    used = 0
    for i, part in enumerate(parts_of(region)):
        for j, (num, den) in enumerate(part.boundary_curves(scale)):
            w = family.curve_basis(num, den)
            root = np.tensordot(w, beta, axes=([0], [0]))
            out = _branch_and_bound(family, region, root, w, size, lo, hi, budget - used)
            used += out.cells
            if out.status != "covered":
                return ZeroExclusion(out.status, used, out.witness)
            cover.pieces.append((i, j, *out.cells_found))
    result = ZeroExclusion("covered", used, cover=cover)
    return verify_cover(family, region, result) if verify else result


def verify_cover(family: BernsteinFamily, region: Region, result: ZeroExclusion) -> ZeroExclusion:
    """The exact pass on a ``"covered"`` result: ``"proved"`` if every cell of its cover
    excludes 0 in exact arithmetic (after at most :data:`REFINE_CELLS` further cells) and
    the centre of the box is exactly inside ``Gamma'``; ``"unverified"`` otherwise."""
    cover = result.cover
    if result.status != "covered" or cover is None:
        return result
    poly = family.poly
    exact = poly.exact
    if exact is None:
        return ZeroExclusion(
            "unverified",
            result.cells,
            cover=cover,
            notes=[
                f"{poly.name}: the coefficients are not polynomials with rational "
                "coefficients, so the search's cover has no exact check"
            ],
        )
    lo = [Fraction(x) for x in cover.lo]
    hi = [Fraction(x) for x in cover.hi]
    if not region.exact_inside(exact.at([(a + b) / 2 for a, b in zip(lo, hi)])):
        return ZeroExclusion(
            "unverified",
            result.cells,
            cover=cover,
            notes=["the centre of the box is not proved inside Gamma in exact arithmetic"],
        )
    degrees = family.degrees
    parts = parts_of(region)
    decided, extra = 0, 0
    for i, j, c_lo, c_hi, u in cover.pieces:
        curve = parts[i].rational_boundary(Fraction(cover.scale))[j]
        tensor = ExactRootTensor(exact, degrees, lo, hi, curve)
        for a, b, d in zip(c_lo, c_hi, u):
            levels, js = zip(*(dyadic(x, y) for x, y in zip(a, b)))
            decided += 1
            if tensor.excludes(levels, js, complex(d)):
                continue
            ok, used = tensor.refine(levels, js, REFINE_CELLS - extra)
            extra += used
            decided += used
            if not ok:
                return ZeroExclusion(
                    "unverified",
                    result.cells,
                    cover=cover,
                    exact_cells=decided,
                    notes=[
                        "a cell excluded by the floating-point search was not confirmed in "
                        f"exact arithmetic within {REFINE_CELLS} further cells: no proof"
                    ],
                )
    return ZeroExclusion("proved", result.cells, cover=cover, exact_cells=decided)


@dataclass
class _Search:
    status: str
    cells: int
    witness: Witness | None = None
    cells_found: tuple = ()


def _branch_and_bound(family, region, root, w, size, lo, hi, budget) -> _Search:
    # the size of the terms summed into any coefficient, times the search margin
    terms = np.abs(w).max(axis=1) @ size
    tol = SEARCH_MARGIN * max(float(terms), np.finfo(float).tiny)
    dims = root.ndim
    # memory bounds: a batch and the pending cells each hold at most _MEMORY numbers
    batch = int(max(1, min(_BATCH, _MEMORY // root.size)))
    pending_cap = max(4 * batch, _MEMORY // root.size)
    stack = [(root[None], np.zeros((1, dims)), np.ones((1, dims)))]
    pending = 1
    cells = 0
    found_lo, found_hi, found_u = [], [], []
    while stack:
        take = [stack.pop()]
        while stack and sum(len(x[0]) for x in take) < batch:
            take.append(stack.pop())
        b, c_lo, c_hi = (np.concatenate(x) for x in zip(*take))
        if len(b) > batch:
            stack.append((b[batch:], c_lo[batch:], c_hi[batch:]))
            b, c_lo, c_hi = b[:batch], c_lo[:batch], c_hi[:batch]
        pending -= len(b)
        cells += len(b)
        ok, u = separating_directions(b.reshape(len(b), -1), np.full(len(b), tol))
        found_lo.append(c_lo[ok])
        found_hi.append(c_hi[ok])
        found_u.append(u[ok])
        if ok.all():
            continue
        b, c_lo, c_hi = b[~ok], c_lo[~ok], c_hi[~ok]
        q = probes(lo, hi, c_lo[:, 1:], c_hi[:, 1:])
        bad = ~region.stable(family.poly.coefficients(q))
        for k in np.flatnonzero(bad)[:4]:
            found = certified_witness(family.poly, region, q[k])
            if found is not None:
                return _Search("witness", cells, found)
        if cells >= budget or pending + 2 * len(b) > pending_cap:
            return _Search("budget", cells)
        pending += 2 * len(b)
        axis = split_axis(b)
        for a in np.unique(axis):
            sel = axis == a
            low, up = split_half(b[sel], a + 1)
            m_lo, m_hi = c_lo[sel], c_hi[sel]
            half = 0.5 * (m_lo[:, a] + m_hi[:, a])
            up_lo, low_hi = m_lo.copy(), m_hi.copy()
            up_lo[:, a] = half
            low_hi[:, a] = half
            stack.append((up, up_lo, m_hi))
            stack.append((low, m_lo, low_hi))
    found = (np.concatenate(found_lo), np.concatenate(found_hi), np.concatenate(found_u))
    return _Search("covered", cells, cells_found=found)
