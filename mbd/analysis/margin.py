"""The box scaling margin as a certified bracket ``k_lo <= k* <= k_hi``.

Theory and sources: docs/THEORY.md §13.7.

``k*`` is the largest ``k`` for which the box scaled by ``k`` about its centre,
``Q(k)``, is robustly Gamma-stable.  :func:`margin_bracket` returns

- ``k_lo`` with a proof that ``Q(k_lo)`` is Gamma-stable (``certificate`` names it): the
  float ``k_lo`` is the rational that was verified, on a box rounded outwards
  (:func:`~mbd.analysis.exact.outward_box`);
- ``k_hi`` with a ``witness``: a parameter point of ``Q(k_hi)`` whose polynomial provably
  has a root outside Gamma, or a root at infinity where the degree drops
  (:func:`~mbd.analysis.witness.certified_witness`); ``k_hi`` is the point's scaling
  computed exactly and rounded up (:func:`~mbd.analysis.exact.scale_up`).

Methods:

- **Interval polynomials** (Hurwitz region, every parameter in one coefficient, affine):
  Kharitonov's theorem (V. L. Kharitonov, *Differential'nye Uravneniya* 14 (1978)
  2086-2088; Barmish 1994, Ch. 5; Bhattacharyya, Chapellat and Keel 1995, Ch. 5): ``Q(k)``
  is Hurwitz iff the four Kharitonov polynomials of its coefficient intervals are, so
  bisection on ``k`` is exact; ``k_lo`` is certified by the Routh test of the four
  polynomials in exact rational arithmetic and ``k_hi`` is witnessed by the parameter
  vertex of the unstable Kharitonov polynomial.  Bisection runs to a relative width of
  ``1e-9``.
- **Everything else with polynomial dependence** (affine, multilinear, polynomial; any
  region): ``k_lo`` from certified zero exclusion with Bernstein bounds
  (:mod:`mbd.analysis.certificate`, a branch and bound over frequency and parameters);
  witnesses from vertices of scaled boxes, the grid and the caller's exact boundary
  points (one or two parameters), each moved just past the first crossing on the ray from
  the centre; the bracket is closed by covering just below ``k_hi`` and, when a cover
  fails, by the witnesses it finds or by bisection, until ``k_hi / k_lo - 1 <= rtol`` or
  the budget of cells is spent.  The bisection steers by the floating-point search; the
  largest covered scaling is then re-decided in exact arithmetic
  (:func:`~mbd.analysis.certificate.verify_cover`), and the next smaller one if that
  fails, so ``k_lo`` is always a scaling whose cover passed the exact pass.
- **No exact form** (coefficients that are not polynomials with rational coefficients,
  such as ``sqrt(q)`` or ``pi q``): the same bisection with zero exclusion on interval
  enclosures of the coefficients (:mod:`mbd.analysis.interval_cover`), every cell a
  proof; coefficients without an enclosure (an operation the enclosures do not know)
  have no certificate beyond ``k_lo = 0``, only witnesses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from mbd.analysis.boundary import segment_crossings
from mbd.analysis.box import ParameterBox
from mbd.analysis.certificate import BernsteinFamily, ZeroExclusion, exclude_zero, verify_cover
from mbd.analysis.exact import outward_box, routh_exact, scale_up
from mbd.analysis.interval_cover import IntervalFamily, exclude_zero_intervals
from mbd.analysis.kharitonov import kharitonov_polynomials
from mbd.analysis.polynomial import CharPoly
from mbd.analysis.regions import Hurwitz, Region
from mbd.analysis.routh import hurwitz_stable
from mbd.analysis.witness import Witness, certified_witness

__all__ = ["MarginBracket", "is_interval_polynomial", "margin_bracket"]

KHARITONOV_RTOL = 1e-9
CENTRE_ONLY = "none beyond k_lo = 0"
CERT_BERNSTEIN = (
    "zero exclusion on the boundary of Gamma with Bernstein bounds (branch and bound, every "
    "cell re-decided in exact rational arithmetic)"
)
CERT_INTERVALS = (
    "zero exclusion on the boundary of Gamma with interval enclosures of the coefficients "
    "(mpmath.iv, outward rounding; every cell decided in exact rational arithmetic)"
)
#: Cells per proof attempt and in all with interval enclosures (each costs about a
#: millisecond, a hundred times a Bernstein cell of the search).
INTERVAL_CELLS = 4000
INTERVAL_BUDGET = 40_000


@dataclass
class MarginBracket:
    """``k_lo`` (proved by ``certificate``) and ``k_hi`` (witnessed by ``witness``, a
    parameter point with the root ``witness_root`` certified outside Gamma, or, when
    ``witness_kind`` is ``"degree drop"``, a vanishing leading coefficient and
    ``witness_root`` ``None``; ``inf`` and ``None`` when no witness was found up to
    ``k_max``).  ``capped``: ``Q(k_max)`` was proved stable.  ``converged``:
    ``k_hi / k_lo - 1 <= rtol``.  ``cells``: branch-and-bound cells of the search;
    ``exact_cells``: cells decided in exact arithmetic."""

    k_lo: float
    k_hi: float
    witness: np.ndarray | None
    witness_root: complex | None
    certificate: str
    capped: bool = False
    converged: bool = False
    cells: int = 0
    notes: list[str] = field(default_factory=list)
    witness_kind: str | None = None
    exact_cells: int = 0

    @classmethod
    def witnessed(cls, k_lo: float, k_hi: float, w: Witness | None, certificate: str, **kw):
        """A bracket whose upper end is the :class:`~mbd.analysis.witness.Witness` ``w``."""
        if w is None:
            return cls(k_lo, k_hi, None, None, certificate, **kw)
        return cls(k_lo, k_hi, w.q, w.root, certificate, witness_kind=w.kind, **kw)


def is_interval_polynomial(poly: CharPoly) -> bool:
    """Affine coefficients and no parameter in two coefficients: an interval polynomial."""
    return poly.dependence() == "affine" and poly.independent_coefficients()


def _affine_maps(poly: CharPoly) -> tuple[list[Fraction], list[list[Fraction]]] | None:
    """Exact ``a_j(q) = c_j + sum_i g_ji q_i`` (``None`` without rational coefficients)."""
    if poly.exact is None:
        return None
    const, grad = [], []
    for row in poly.exact.terms:
        c0, g = Fraction(0), [Fraction(0)] * len(poly.params)
        for monom, value in row:
            if sum(monom) == 0:
                c0 += value
            else:
                g[monom.index(1)] += value
        const.append(c0)
        grad.append(g)
    return const, grad


class _Kharitonov:
    """Kharitonov's four polynomials of ``Q(k)`` for an interval polynomial."""

    def __init__(self, poly: CharPoly, box: ParameterBox, maps):
        self.poly, self.box = poly, box
        const, grad = maps
        lo = [Fraction(float(x)) for x in box.lo]
        hi = [Fraction(float(x)) for x in box.hi]
        self.c = [(a + b) / 2 for a, b in zip(lo, hi)]
        self.h = [(b - a) / 2 for a, b in zip(lo, hi)]
        self.const, self.grad = const, grad
        # a_j over Q(k) = a_j(centre) +- k r_j, exactly
        self.mid = [c0 + sum(g * ci for g, ci in zip(row, self.c)) for c0, row in zip(const, grad)]
        self.rad = [sum(abs(g) * hi_ for g, hi_ in zip(row, self.h)) for row in grad]
        self.mid_f = np.array([float(x) for x in self.mid])
        self.rad_f = np.array([float(x) for x in self.rad])

    def stable(self, k: float) -> bool:
        lo, hi = self.mid_f - k * self.rad_f, self.mid_f + k * self.rad_f
        if lo[-1] <= 0 <= hi[-1]:
            return False
        return bool(hurwitz_stable(kharitonov_polynomials(lo, hi)).all())

    def proved(self, k: float) -> bool:
        """Exact: the four Kharitonov polynomials of ``Q(k)`` are Hurwitz (rationals)."""
        kk = Fraction(k)
        lo = [m - kk * r for m, r in zip(self.mid, self.rad)]
        hi = [m + kk * r for m, r in zip(self.mid, self.rad)]
        if lo[-1] <= 0 <= hi[-1]:
            return False
        pattern = ((0, 0, 1, 1), (1, 1, 0, 0), (1, 0, 0, 1), (0, 1, 1, 0))
        for pat in pattern:
            coeffs = [hi[j] if pat[j % 4] else lo[j] for j in range(len(lo))]
            if not routh_exact(coeffs):
                return False
        return True

    def witness(self, k: float) -> Witness | None:
        """The parameter vertex of an unstable Kharitonov polynomial of ``Q(k)``,
        certified (:func:`~mbd.analysis.witness.certified_witness`); also the vertices of
        a degree drop."""
        # the four patterns put a_n at both ends, so a degree drop is among them too
        pats = [(0, 0, 1, 1), (1, 1, 0, 0), (1, 0, 0, 1), (0, 1, 1, 0)]
        c = np.array([float(x) for x in self.c])
        h = np.array([float(x) for x in self.h])
        for pat in pats:
            q = c.copy()
            for j, row in enumerate(self.grad):
                up = 1.0 if pat[j % 4] else -1.0
                for i, g in enumerate(row):
                    if g != 0:
                        q[i] = c[i] + up * np.sign(float(g)) * k * h[i]
            found = certified_witness(self.poly, Hurwitz(), q)
            if found is not None:
                return found
        return None


def _kharitonov_bracket(poly, box, k_max, maps) -> MarginBracket:
    kh = _Kharitonov(poly, box, maps)
    cert = "Kharitonov (four polynomials, Routh test in exact rational arithmetic)"
    if kh.stable(k_max) and kh.proved(k_max):
        return MarginBracket(k_max, math.inf, None, None, cert, capped=True)
    lo, hi = 0.0, k_max
    for _ in range(200):  # halving: about 40 steps to the relative width
        if hi - lo <= KHARITONOV_RTOL * 0.25 * hi:
            break
        mid = 0.5 * (lo + hi)
        if kh.stable(mid):
            lo = mid
        else:
            hi = mid
    notes = []
    for j in range(32):  # rounding of the float bisection: step down until exact Routh agrees
        if lo == 0 or kh.proved(lo):
            break
        lo *= 1 - KHARITONOV_RTOL * 0.25 * 2**j
    else:
        lo = 0.0
        notes.append("the exact Routh test did not confirm the bisection: no certified bound")
    found = None
    for j in range(60):  # just past the bisection, geometrically, until a witness is certified
        found = kh.witness(hi * (1 + KHARITONOV_RTOL * 0.1 * 2**j))
        if found is not None:
            break
    if found is None:
        notes.append("no Kharitonov vertex beyond the bisection was certified as a witness")
        return MarginBracket(lo, math.inf, None, None, cert, notes=notes)
    k_hi = scale_up(box.lo, box.hi, found.q)
    return MarginBracket.witnessed(
        lo, k_hi, found, cert, converged=k_hi / max(lo, 1e-300) - 1 <= 1e-6
    )


def _scaled_witness(box: ParameterBox, w: Witness | None) -> tuple[float, Witness] | None:
    return None if w is None else (scale_up(box.lo, box.hi, w.q), w)


def _past_crossing(poly, region, box, target, n=513):
    """The first crossing on the ray centre -> target, moved just past it until a witness
    is certified there: ``(k, witness)`` or ``None``."""
    c = box.center
    hits = segment_crossings(poly, region, c, target, n)
    lam = [h.lam for h in hits if np.isfinite(h.lam)]
    if not lam:
        return _scaled_witness(box, certified_witness(poly, region, target))
    first = min(lam)
    for j in range(40):
        x = min(first * (1 + 1e-12 * 4**j), 1.0)
        q = c + x * (target - c)
        found = certified_witness(poly, region, q)
        if found is not None:
            return _scaled_witness(box, found)
        if x == 1.0:
            break
    return None


def _witness_search(poly, region, box, k_max, candidates):
    """Certified witnesses: the candidates themselves (a degree drop is a witness where it
    is), and vertices of scaled boxes and the candidates moved back along their rays to
    just past the first crossing; the best ``(k, witness)`` or ``None``."""
    best = None
    pts = [np.asarray(q, float) for q in candidates]
    for q in pts[:16]:
        hit = _scaled_witness(box, certified_witness(poly, region, q))
        if hit is not None and (best is None or hit[0] < best[0]):
            best = hit
    k = 1.0
    while k <= k_max * (1 + 1e-12):
        big = box.scaled(k)
        v = big.vertices() if box.dim <= 10 else np.stack([big.lo, big.hi])
        bad = ~region.stable(poly.coefficients(v))
        if bad.any():
            pts += list(v[bad][:16])
            break
        k *= 2.0
    scored = sorted(pts, key=lambda q: float(box.scale_of(q)[0]))[:12]
    for q in scored:
        if np.allclose(q, box.center):
            continue
        far = box.center + 1.05 * (q - box.center)
        hit = _past_crossing(poly, region, box, far)
        if hit is not None and (best is None or hit[0] < best[0]):
            best = hit
    return best


def margin_bracket(
    poly: CharPoly,
    region: Region,
    box: ParameterBox,
    *,
    k_max: float = 100.0,
    rtol: float = 1e-3,
    budget: int = 200_000,
    call_budget: int = 40_000,
    candidates: list[np.ndarray] | None = None,
) -> MarginBracket:
    """Bracket the box scaling margin ``k*`` of ``poly`` on ``box`` for ``region``.

    Parameters
    ----------
    poly, region, box:
        The family, its Gamma region and the box (names in ``poly.params`` order).
    k_max:
        Largest scaling searched; ``capped`` when ``Q(k_max)`` is proved stable.
    rtol:
        Stop when ``k_hi / k_lo - 1 <= rtol`` (Kharitonov: ``1e-9``).
    budget, call_budget:
        Branch-and-bound cells in all and per proof attempt.
    candidates:
        Parameter points likely beyond the margin (exact boundary points, grid points,
        points where the degree drops).

    Returns
    -------
    MarginBracket
    """
    centre = certified_witness(poly, region, box.center)
    if centre is not None:
        return MarginBracket.witnessed(0.0, 0.0, centre, "none", converged=True)
    if not region.stable(poly.coefficients(box.center[None]))[0]:
        note = "the centre is on the boundary of Gamma (no root is certified outside it)"
        return MarginBracket(0.0, math.inf, None, None, "none", notes=[note])
    if isinstance(region, Hurwitz) and is_interval_polynomial(poly):
        maps = _affine_maps(poly)
        if maps is not None:
            return _kharitonov_bracket(poly, box, k_max, maps)
    family = BernsteinFamily(poly)
    hit = _witness_search(poly, region, box, k_max, candidates or [])
    k_hi, w = (math.inf, None) if hit is None else hit
    notes: list[str] = []
    exact = family.certifiable and poly.exact is not None
    intervals = IntervalFamily(poly)
    if exact:
        cert = CERT_BERNSTEIN
    elif intervals.enclosable(box.center):
        # no exact form: interval enclosures, every cell a proof, fewer cells per call
        cert, call_budget = CERT_INTERVALS, min(call_budget, INTERVAL_CELLS)
        budget = min(budget, INTERVAL_BUDGET)
    else:
        notes.append(
            "the coefficients have no exact form and no interval enclosure here: no "
            "certificate, no proved bound beyond k_lo = 0"
        )
        return MarginBracket.witnessed(0.0, k_hi, w, CENTRE_ONLY, notes=notes)
    scale = _frequency_scale(poly, box)
    used = 0
    covered: list[tuple[float, ZeroExclusion]] = []
    ceiling = min(k_hi, k_max)
    k_lo, first_try = 0.0, True

    def attempt(k):
        nonlocal used
        lo, hi = (np.array(x) for x in outward_box(box.lo, box.hi, k))
        cells = min(call_budget, budget - used)
        if exact:
            res = exclude_zero(family, region, lo, hi, budget=cells, scale=scale, verify=False)
        else:
            res = exclude_zero_intervals(intervals, region, lo, hi, budget=cells, scale=scale)
        used += res.cells
        if res.status in ("covered", "proved"):
            covered.append((k, res))
        return res

    def witnessed(res):
        nonlocal k_hi, w
        hit = _past_crossing(poly, region, box, res.witness.q) or _scaled_witness(box, res.witness)
        if hit[0] < k_hi:
            k_hi, w = hit

    if math.isinf(k_hi):
        res = attempt(k_max)
        if res.status == "witness":
            witnessed(res)
        ceiling = min(k_hi, k_max)
        if res.status in ("covered", "proved"):
            k_lo, ceiling = k_max, k_max
    # steer by the floating-point search; the exact pass comes once, at the end
    while used < budget and ceiling / max(k_lo, 1e-300) - 1 > rtol:
        target = ceiling / (1 + 0.5 * rtol) if first_try else 0.5 * (k_lo + ceiling)
        if k_lo < 1 < ceiling and not first_try:
            target = 1.0  # bisecting: settle the verdict on the given box first
        res = attempt(target)
        if res.status in ("covered", "proved"):
            k_lo = target
            first_try = False
        elif res.status == "witness":
            witnessed(res)
            ceiling = min(ceiling, k_hi)
            first_try = True
        else:
            ceiling = target
            first_try = False
    k_lo, exact_cells = 0.0, 0
    for k, res in sorted(covered, key=lambda x: -x[0]):
        done = res if res.status == "proved" else verify_cover(family, region, res)
        exact_cells += done.exact_cells
        if done.status == "proved":
            k_lo = k
            break
        notes += [
            f"the cover of the box scaled by {k:.6g} failed the exact pass: {n}" for n in done.notes
        ]
    capped = k_lo == k_max and math.isinf(k_hi)
    converged = k_hi / max(k_lo, 1e-300) - 1 <= rtol
    if k_lo == 0:
        cert = CENTRE_ONLY
    if not converged and not capped:
        notes.append(
            f"bracket not closed to {rtol:g} within {budget} branch-and-bound cells "
            f"({used} used): reported as it stands"
        )
    return MarginBracket.witnessed(
        k_lo,
        k_hi,
        w,
        cert,
        capped=capped,
        converged=converged,
        cells=used,
        notes=notes,
        exact_cells=exact_cells,
    )


def _frequency_scale(poly: CharPoly, box: ParameterBox) -> float:
    """Geometric mean of the centre's root moduli, ``|a_0 / a_n|**(1/n)`` (1 if 0)."""
    a = poly.coefficients(box.center[None])[0]
    if a[0] == 0 or a[-1] == 0:
        return 1.0
    return float(abs(a[0] / a[-1]) ** (1.0 / poly.degree))
