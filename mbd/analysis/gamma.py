"""Robust Gamma-stability of a polynomial family on a box: one call, one verdict.

Theory and sources: docs/THEORY.md §13.7.

:func:`analyse` validates the problem (parameters, region, degree, cost), searches for
witnesses and certifies a margin, and combines the results into a :class:`GammaResult`.
Every verdict carries its proof:

- ``margin`` is a certified lower bound ``k_lo`` of the box scaling margin ``k*`` (the box
  scaled by ``k_lo`` about its centre is *proved* Gamma-stable; ``certificate`` names the
  proof), ``margin_upper`` an upper bound ``k_hi`` with a ``witness``: a parameter point
  of the box scaled by ``k_hi`` whose polynomial provably has a root outside Gamma, or
  where the leading coefficient vanishes (the degree drops: a root at infinity)
  (:mod:`mbd.analysis.margin`, :mod:`mbd.analysis.witness`);
- ``stable`` is ``True`` only when ``k_lo >= 1``, ``False`` only when the witness lies in
  the box (``k_hi <= 1``), and ``"unknown"`` otherwise.  Grids, boundary curves and
  vertex/edge results search for witnesses; they never prove.

``method`` chooses how witnesses are searched (the proof is the same for all):

- ``boundary``: exact crossings (one parameter) or boundary curves (two parameters);
- ``kharitonov``: Kharitonov's polynomials / the edge theorem (notes say when they are
  sufficient);
- ``grid``: the gridded sweep only;
- ``auto``: ``boundary`` for one or two parameters, ``kharitonov`` for affine families of
  more, ``grid`` otherwise.

Every method also sweeps a grid for the worst-case parameters (smallest Gamma margin).

Example
-------
>>> from mbd.analysis.polynomial import from_expression
>>> from mbd.analysis.regions import Hurwitz
>>> p = from_expression("(39 + 2*q1)*s^3 + 54*s^2 + (14.5 + q1)*s + 1", ["q1"])
>>> r = analyse(p, Hurwitz(), ParameterBox.parse(["q1=0:1"]))
>>> r.stable, r.margin <= 385 / 13 <= r.margin_upper, r.margin_upper / r.margin - 1 < 1e-6
(True, True, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import brentq

from mbd.analysis.boundary import (
    BoundaryResult,
    Crossing,
    boundary_1d,
    boundary_2d,
)
from mbd.analysis.box import BoxError, ParameterBox
from mbd.analysis.certificate import BernsteinFamily
from mbd.analysis.kharitonov import VertexEdgeResult, vertex_edge_test
from mbd.analysis.margin import MarginBracket, margin_bracket
from mbd.analysis.polynomial import CharPoly, PolynomialError, UnknownSymbol
from mbd.analysis.regions import Region, RegionError, roots_batch
from mbd.analysis.sweep import SweepResult, grid_points, sweep
from mbd.analysis.witness import exact_degree_drops

__all__ = [
    "MAX_DEGREE",
    "METHODS",
    "UNKNOWN",
    "CostError",
    "DegreeTooHigh",
    "GammaResult",
    "Unknown",
    "analyse",
    "default_grid",
    "degree_drops",
]

METHODS = ("auto", "grid", "boundary", "kharitonov")

#: Largest degree analysed by default: Routh tests, companion eigenvalues and the
#: Bernstein tensors grow with it, and beyond it rounding hides the answer.
MAX_DEGREE = 40
#: Grid points of one sweep at most (about a minute of verdicts at the slowest rate).
MAX_GRID_POINTS = 1 << 24
#: Entries of one Bernstein cell at most (``(r n + 1) prod(d_i + 1)`` complex numbers).
MAX_TENSOR = 1 << 18


class Unknown(str):
    """The verdict ``"unknown"``: a string (JSON ``"unknown"``) that is false in a
    condition, so ``if result.stable:`` never takes an unproved box for a stable one."""

    def __bool__(self) -> bool:
        return False


UNKNOWN = Unknown("unknown")


class CostError(PolynomialError):
    """A problem whose estimated cost is beyond what one run should spend."""


class DegreeTooHigh(CostError):
    """A polynomial of a degree above the ``max_degree`` limit of :func:`analyse`."""


@dataclass
class GammaResult:
    """Verdict and evidence.

    ``stable``: ``True`` (proved for the box), ``False`` (a witness in the box) or
    ``"unknown"``.  ``margin`` = ``k_lo``, proved by ``certificate``; ``margin_upper`` =
    ``k_hi``, witnessed by ``witness`` (``witness_root`` is its root certified outside
    Gamma, ``witness_outside`` how far, in the units of the region's margin;
    ``witness_kind`` is ``"root"``, or ``"degree drop"`` where the leading coefficient
    vanishes at the witness and ``witness_root`` is ``None``: a root at infinity);
    ``inf`` and ``None`` when no witness was found up to the search
    limit, then ``capped`` says whether the limit itself was proved.  ``worst`` is the
    grid point of smallest Gamma margin; ``critical`` the crossing next to the witness
    and ``critical_frequency`` the ``|Im|`` of its root on the boundary of Gamma.
    """

    stable: bool | Unknown
    margin: float
    margin_upper: float
    witness: dict[str, float] | None
    witness_root: complex | None
    witness_outside: float
    witness_kind: str | None
    certificate: str
    capped: bool
    converged: bool
    worst: dict[str, float] | None
    worst_margin: float
    critical: dict[str, float] | None
    critical_kind: str | None
    critical_frequency: float
    method: str
    region: str
    polynomial: str
    notes: list[str] = field(default_factory=list)
    boundary: BoundaryResult | None = None
    sweep: SweepResult | None = None
    vertex_edge: VertexEdgeResult | None = None
    bracket: MarginBracket | None = None

    def to_json(self) -> dict[str, Any]:
        def num(x):
            return None if x is None or not math.isfinite(x) else float(x)

        root = self.witness_root
        return {
            "stable": "unknown" if self.stable is UNKNOWN else bool(self.stable),
            "margin": num(self.margin),
            "margin_upper": num(self.margin_upper),
            "witness": self.witness,
            "witness_root": None if root is None else [root.real, root.imag],
            "witness_outside": num(self.witness_outside),
            "witness_kind": self.witness_kind,
            "certificate": self.certificate,
            "margin_capped": self.capped,
            "margin_converged": self.converged,
            "worst": self.worst,
            "worst_margin": num(self.worst_margin),
            "critical": self.critical,
            "critical_kind": self.critical_kind,
            "critical_frequency": num(self.critical_frequency),
            "method": self.method,
            "region": self.region,
            "polynomial": self.polynomial,
            "notes": self.notes,
        }


def degree_drops(
    poly: CharPoly, box: ParameterBox, n: int = 65
) -> tuple[list[np.ndarray], list[str]]:
    """Points of the box where the leading coefficient ``a_n`` vanishes: the exact zeros
    on the lines through the centre (:func:`~mbd.analysis.witness.exact_degree_drops`,
    which also finds where ``a_n`` only touches 0), then the vertices and a grid (a zero
    there, or a sign change located on a segment by Brent's method): the infinite-root
    boundary.  Candidates for witnesses: where ``a_n`` is exactly 0 the degree drops (a
    root at infinity), and just past a sign change a root comes in from infinity
    (:func:`~mbd.analysis.witness.certified_witness` decides).  The second list names
    exact zeros in the box that no float holds, as ``"q1 = 3/10"``."""
    exact, elsewhere = exact_degree_drops(poly, box.lo, box.hi)
    unnamed = [", ".join(f"{box.names[i]} = {v}" for i, v in point.items()) for point in elsewhere]
    pts = [box.vertices(), np.atleast_2d(box.center)]
    total = n**box.dim
    if total <= 1 << 18:
        pts.append(grid_points(box, n, 0, total))
    q = np.concatenate(pts)
    lead = poly.coefficients(q)[:, -1]
    out = exact[:4] + list(q[lead == 0][:4])
    if np.any(lead > 0) and np.any(lead < 0):
        qa, qb = q[np.argmax(lead > 0)], q[np.argmax(lead < 0)]
        x = brentq(lambda t: poly.coefficients((qa + t * (qb - qa))[None])[0, -1], 0, 1)
        out.append(qa + x * (qb - qa))
    return out, unnamed


def default_grid(dim: int, grid: int | None = None) -> int:
    """Grid points per parameter of the sweep: ``grid`` if given, else by dimension
    (2001, 201, 41, 15, then 7, fewer where the grid would exceed its point limit)."""
    if grid is not None:
        return grid
    n = {1: 2001, 2: 201, 3: 41, 4: 15}.get(dim, 7)
    while n > 2 and n**dim > MAX_GRID_POINTS:
        n -= 1
    return n


def _validate(poly: CharPoly, box: ParameterBox, k_max: float, max_degree: int, grid: int):
    """Refuse, with one line naming the problem, what cannot give a trustworthy verdict."""
    if poly.degree > max_degree:
        raise DegreeTooHigh(
            f"{poly.name} has degree {poly.degree} in s, above the limit of {max_degree}: "
            "root tests and certificates lose their accuracy and grow with the degree; "
            f"reduce the model order, or raise the limit (max_degree) to {poly.degree} if "
            "the coefficients are well scaled"
        )
    absent = [
        n
        for n, x in zip(poly.params, poly.symbols)
        if not any(x in getattr(c, "free_symbols", ()) for c in poly.coeffs)
    ]
    if absent:
        raise UnknownSymbol(
            f"{poly.name}: parameter(s) {absent} have a range but do not appear in {poly}; "
            "remove their ranges or write them into the expression"
        )
    for n, lo, hi in zip(box.names, box.lo, box.hi):
        with np.errstate(over="ignore"):
            wide = (hi - lo) * k_max
        if not math.isfinite(wide) or not math.isfinite(abs(lo) + k_max * abs(hi)):
            raise BoxError(
                f"parameter '{n}': range {lo:g}:{hi:g} overflows when scaled by the search "
                f"limit {k_max:g} (the numbers exceed {np.finfo(float).max:.3g}); "
                "give a narrower range or rescale the parameter"
            )
    total = grid**box.dim
    if total > MAX_GRID_POINTS:
        raise CostError(
            f"grid of {grid}^{box.dim} = {total:.3g} points is above the limit of "
            f"{MAX_GRID_POINTS:.3g}; give fewer grid points per parameter"
        )


def _critical(poly: CharPoly, region: Region, q: np.ndarray) -> tuple[str, float]:
    """Kind and frequency of the root of ``P(., q)`` nearest the boundary of Gamma."""
    a = poly.coefficients(q[None])
    r = roots_batch(a)[0]
    if np.any(np.isnan(r)):
        return "infinite", math.nan
    root = complex(r[int(np.argmin(np.abs(region.margin(r))))])
    kind = "real" if abs(root.imag) <= 1e-7 * (1 + abs(root)) else "complex"
    freq = abs(np.angle(root)) if region.discrete else abs(root.imag)
    return kind, float(freq)


def analyse(
    poly: CharPoly,
    region: Region,
    box: ParameterBox,
    *,
    method: str = "auto",
    grid: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    k_max: float = 100.0,
    rtol: float | None = None,
    budget: int = 200_000,
    max_degree: int = MAX_DEGREE,
) -> GammaResult:
    """Decide robust Gamma-stability of ``poly`` over ``box``; see the module docstring.

    Parameters
    ----------
    poly:
        The characteristic polynomial family.
    region:
        The Gamma region (its time domain must match ``poly.discrete``).
    box:
        Ranges of exactly the parameters of ``poly``.
    method:
        One of :data:`METHODS` (how witnesses are searched).
    grid:
        Grid points per parameter of the sweep (default by dimension: 2001, 201, 41, 15, 7).
    scheduler:
        Dask scheduler address for the sweep.
    progress:
        Show a progress bar for the sweep.
    k_max:
        Largest box scaling searched for ``k*``.
    rtol:
        Relative width ``k_hi / k_lo - 1`` at which the bracket stops (default ``1e-6``
        for one or two parameters, ``1e-3`` otherwise; interval polynomials always
        ``1e-9``).
    budget:
        Branch-and-bound cells the certificate may use; the bracket is reported as it
        stands when they run out.
    max_degree:
        Largest degree accepted (:data:`MAX_DEGREE`).

    Returns
    -------
    GammaResult

    Raises
    ------
    UnknownSymbol, RegionError, PolynomialError, CostError, BoxError
        Input that cannot give a trustworthy verdict.
    """
    if method not in METHODS:
        raise PolynomialError(f"method {method!r}: choose one of {', '.join(METHODS)}")
    missing = [n for n in poly.params if n not in box.names]
    if missing:
        raise UnknownSymbol(f"{poly.name}: no range for parameter(s) {missing}")
    unused = [n for n in box.names if n not in poly.params]
    if unused:
        raise UnknownSymbol(
            f"{poly.name}: parameter(s) {unused} have a range but do not appear in {poly}"
        )
    idx = [box.names.index(n) for n in poly.params]
    box = ParameterBox(poly.params, box.lo[idx], box.hi[idx])
    if region.discrete != poly.discrete:
        raise RegionError(
            f"{poly.name} is a {'discrete' if poly.discrete else 'continuous'}-time polynomial "
            f"but the region {region.describe()} is for "
            f"{'discrete' if region.discrete else 'continuous'} time"
        )
    region.check_left_half_plane()
    n = default_grid(box.dim, grid)
    _validate(poly, box, k_max, max_degree, n)
    drops, unnamed = degree_drops(poly, box)
    dep = poly.dependence()
    notes: list[str] = [f"coefficients depend on the parameters: {dep}"]
    for where in unnamed:
        notes.append(
            f"the leading coefficient a{poly.degree} = {poly.coeffs[-1]} vanishes exactly at "
            f"{where}, inside the box (the degree drops there), but no floating-point "
            "parameter point is there to report as a witness"
        )
    if drops:
        where = ", ".join(f"{k} = {v:.6g}" for k, v in box.point(drops[0]).items())
        notes.append(
            f"the leading coefficient a{poly.degree} = {poly.coeffs[-1]} vanishes at or near "
            f"{where}: the infinite-root boundary meets the box, where the degree drops; "
            "witnesses are searched there"
        )
    family = BernsteinFamily(poly)
    if family.certifiable:
        entries = (2 * poly.degree + 1) * math.prod(d + 1 for d in family.degrees)
        if entries > MAX_TENSOR:
            raise CostError(
                f"{poly.name}: a Bernstein cell of the certificate would hold {entries:.3g} "
                f"numbers (degree {poly.degree}, per-parameter degrees {family.degrees}), "
                f"above the limit of {MAX_TENSOR:.3g}; fix some parameters (fewer ranges) "
                "or reduce the model order"
            )
    chosen = method
    if method == "auto":
        chosen = "boundary" if box.dim <= 2 else ("kharitonov" if dep == "affine" else "grid")
    # eigenvalue work grows as degree^3: keep each eigenvalue-based step to seconds
    heavy = max(1.0, (poly.degree / 12) ** 3)
    margins = n**box.dim * heavy <= 1 << 18  # eigenvalue margins run at ~1e5-1e6 points/s
    sw = sweep(poly, region, box, n, margins=margins, scheduler=scheduler, progress=progress)
    ve: VertexEdgeResult | None = None
    bd: BoundaryResult | None = None
    if chosen == "kharitonov":
        ve = vertex_edge_test(poly, region, box)
        notes += ve.notes
        if ve.stable is None:
            chosen = "boundary" if box.dim <= 2 else "grid"
            notes.append(f"falling back to the {chosen} method for the witness search")
    if chosen == "boundary":
        if box.dim == 1:
            bd = boundary_1d(poly, region, box, k_max=k_max, n=max(257, int(8193 / heavy)))
        elif box.dim == 2:
            lines = max(21, int(201 / heavy**0.5))
            bd = boundary_2d(poly, region, box, k_max=k_max, lines=lines)
        else:
            notes.append("more than two parameters: no boundary curves, using the grid")
            chosen = "grid"
        if bd is not None:
            notes += bd.notes
    candidates = drops + _candidates(poly, region, box, sw, bd, ve, n)
    if rtol is None:
        rtol = 1e-6 if box.dim <= 2 else 1e-3
    br = margin_bracket(
        poly, region, box, k_max=k_max, rtol=rtol, budget=budget, candidates=candidates
    )
    notes += br.notes
    if br.k_lo >= 1:
        stable: bool | Unknown = True
    elif br.k_hi <= 1:
        stable = False
    else:
        stable = UNKNOWN
        nearest = (
            f"the nearest witness found is at the scaling {br.k_hi:.6g}"
            if math.isfinite(br.k_hi)
            else f"no witness was found up to the scaling {k_max:g}"
        )
        notes.append(
            f"no verdict: the box is proved stable up to the scaling {br.k_lo:.6g} and "
            f"{nearest}; raise the budget of cells or shrink the box"
        )
    critical, kind, freq = None, None, sw.critical_frequency
    if br.witness is not None and br.k_hi > 0:
        critical = box.point(br.witness)
        kind, freq = _critical(poly, region, br.witness)
    elif br.k_hi == 0:
        kind = "centre"
    witness = None if br.witness is None else box.point(br.witness)
    outside = math.nan
    if br.witness_root is not None:
        outside = float(-region.margin(np.array([br.witness_root]))[0])
    return GammaResult(
        stable=stable,
        margin=float(br.k_lo),
        margin_upper=float(br.k_hi),
        witness=witness,
        witness_root=br.witness_root,
        witness_outside=outside,
        witness_kind=br.witness_kind,
        certificate=br.certificate,
        capped=br.capped,
        converged=br.converged,
        worst=sw.worst,
        worst_margin=sw.worst_margin,
        critical=critical,
        critical_kind=kind,
        critical_frequency=freq,
        method=chosen,
        region=region.describe(),
        polynomial=str(poly),
        notes=notes,
        boundary=bd,
        sweep=sw,
        vertex_edge=ve,
        bracket=br,
    )


def _candidates(poly, region, box, sw, bd, ve, n) -> list[np.ndarray]:
    """Points likely beyond the margin: exact crossings, a failing edge, unstable grid
    points of the box and of a few enlarged boxes (a search, never a proof)."""
    out: list[np.ndarray] = []
    if bd is not None:
        crossings: list[Crossing] = list(bd.crossings)
        if bd.critical is not None:
            crossings.insert(0, bd.critical)
        out += [c.q for c in crossings if c.kind != "centre"][:16]
    if ve is not None and ve.failing is not None:
        out.append(ve.failing.q)
    if not sw.stable and sw.worst is not None:
        out.append(np.array([sw.worst[k] for k in box.names]))
    for k in (1.0, 2.0, 4.0, 16.0):
        big = box.scaled(k)
        m = max(3, min(n, int(round((1 << 14) ** (1 / box.dim)))))
        if m**box.dim > 1 << 16:
            break
        q = grid_points(big, m, 0, m**box.dim)
        bad = ~region.stable(poly.coefficients(q))
        if bad.any():
            ks = box.scale_of(q[bad])
            out += list(q[bad][np.argsort(ks)[:8]])
            break
    return out
