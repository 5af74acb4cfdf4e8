"""Frazer–Duncan boundary crossing, computed exactly: where a root reaches the boundary of
Gamma as the parameters move.

Theory and sources: docs/THEORY.md §13.4.

A family that is Gamma-stable at the centre of the box stays Gamma-stable on a connected
set of parameters until a root crosses the boundary of Gamma.  The crossing set has three
parts:

- the *real-root boundary*: a real root on the boundary of Gamma (``P(sigma_0, q) = 0`` for
  the real boundary points ``sigma_0``; ``a_0(q) = 0`` for Hurwitz);
- the *complex-root boundary*: a complex pair on the boundary, found by solving the
  mapping equations ``Re P(s(t), q) = Im P(s(t), q) = 0`` along a parametrisation
  ``s(t)`` of the boundary (the parameter space method);
- the *infinite-root boundary*: ``a_n(q) = 0``, the degree drops and a root runs off to
  infinity.

One parameter (or any segment of parameter space): :func:`segment_crossings` brackets
sign changes of the Gamma margin and of ``a_n`` on a grid and refines them with Brent's
method to machine precision.  Two parameters: :func:`boundary_2d` gives the curves in the
parameter plane (exact mapping equations when ``P`` is affine in the two parameters, exact
crossings along a family of grid lines otherwise); more parameters use 2-D slices.  The box
scaling margin ``k*`` is the scaled (infinity-norm) distance from the box centre to the
nearest crossing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from mbd.analysis.box import BoxError, ParameterBox
from mbd.analysis.polynomial import CharPoly, PolynomialError
from mbd.analysis.regions import Region, roots_batch

__all__ = [
    "BoundaryResult",
    "Crossing",
    "Curve",
    "boundary_1d",
    "boundary_2d",
    "boundary_slices",
    "segment_crossings",
    "stability_intervals",
]


@dataclass
class Crossing:
    """A parameter point where a root lies on the boundary of Gamma.

    ``kind`` is ``"real"``, ``"complex"`` or ``"infinite"`` (degree drop); ``root`` the
    root on the boundary (``nan`` for a degree drop); ``frequency`` its ``|Im|`` (its angle
    for discrete time); ``lam`` the position on the segment that found it.
    """

    q: np.ndarray
    kind: str
    root: complex
    frequency: float
    lam: float = math.nan


@dataclass
class Curve:
    """A boundary curve in the parameter plane; ``points`` has shape ``(K, 2)``, with
    NaN rows separating branches; ``connected`` is false for scattered exact points."""

    kind: str
    points: np.ndarray
    connected: bool = True


@dataclass
class BoundaryResult:
    """Exact boundary analysis of a box.

    ``stable``: Gamma-stable on the whole box; ``k_star``: the box scaling margin (capped
    at ``k_max``, then ``capped`` is true); ``critical``: the crossing that fixes ``k*``.
    """

    box: ParameterBox
    stable: bool
    k_star: float
    capped: bool
    critical: Crossing | None
    crossings: list[Crossing] = field(default_factory=list)
    curves: list[Curve] = field(default_factory=list)
    plane: tuple[str, ...] = ()
    fixed: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _classify(poly: CharPoly, region: Region, q: np.ndarray) -> tuple[str, complex]:
    a = poly.coefficients(q[None, :])
    r = roots_batch(a)[0]
    if np.any(np.isnan(r)):
        return "infinite", complex("nan")
    k = int(np.argmin(np.abs(region.margin(r))))
    root = complex(r[k])
    tol = 1e-7 * (1 + abs(root))
    return ("real" if abs(root.imag) <= tol else "complex"), root


def _freq(region: Region, root: complex) -> float:
    if np.isnan(root):
        return math.nan
    return float(abs(np.angle(root)) if region.discrete else abs(root.imag))


def segment_crossings(
    poly: CharPoly, region: Region, qa: Sequence[float], qb: Sequence[float], n: int = 2049
) -> list[Crossing]:
    """All crossings on the segment ``qa -> qb`` (sorted along it), to machine precision.

    A crossing is bracketed on an ``n``-point grid, so two crossings closer than the grid
    spacing (a tangency) can be missed; increase ``n`` to resolve them.
    """
    qa, qb = np.asarray(qa, float), np.asarray(qb, float)
    lam = np.linspace(0.0, 1.0, n)
    q = qa + lam[:, None] * (qb - qa)
    a = poly.coefficients(q)
    g = region.polynomial_margin(a)[0]
    lead = a[:, -1]

    def at(x):
        return qa + x * (qb - qa)

    def margin(x):
        m = region.polynomial_margin(poly.coefficients(at(x)[None, :]))[0][0]
        return -1e300 if not np.isfinite(m) else m

    def leading(x):
        return poly.coefficients(at(x)[None, :])[0, -1]

    out: list[Crossing] = []
    pos = g > 0
    lsign = np.sign(lead)
    for k in range(n - 1):
        x0, x1 = lam[k], lam[k + 1]
        if lsign[k] == 0:
            out.append(Crossing(at(x0), "infinite", complex("nan"), math.nan, x0))
        elif lsign[k + 1] == 0:
            continue  # recorded as the next interval's start
        elif lsign[k] != lsign[k + 1]:
            x = brentq(leading, x0, x1, xtol=1e-15, rtol=1e-15)
            out.append(Crossing(at(x), "infinite", complex("nan"), math.nan, x))
        elif pos[k] != pos[k + 1]:
            x = brentq(margin, x0, x1, xtol=1e-15, rtol=1e-15)
            kind, root = _classify(poly, region, at(x))
            out.append(Crossing(at(x), kind, root, _freq(region, root), x))
    if lsign[-1] == 0:
        out.append(Crossing(q[-1], "infinite", complex("nan"), math.nan, 1.0))
    return out


def stability_intervals(
    poly: CharPoly, region: Region, lo: float, hi: float, n: int = 4097
) -> tuple[list[tuple[float, float]], list[Crossing]]:
    """For one parameter: the sub-intervals of ``[lo, hi]`` where ``P`` is Gamma-stable,
    and the crossings that bound them."""
    if len(poly.params) != 1:
        raise PolynomialError(
            f"{poly.name}: stability intervals need a polynomial in exactly one parameter, "
            f"not {len(poly.params)} ({', '.join(map(str, poly.params))})"
        )
    cross = segment_crossings(poly, region, [lo], [hi], n)
    cuts = [lo] + [float(c.q[0]) for c in cross] + [hi]
    intervals = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b <= a:
            continue
        mid = poly.coefficients(np.array([[0.5 * (a + b)]]))
        if region.stable(mid)[0]:
            if intervals and intervals[-1][1] == a:
                intervals[-1] = (intervals[-1][0], b)
            else:
                intervals.append((a, b))
    return intervals, cross


def _centre_stable(poly: CharPoly, region: Region, box: ParameterBox) -> bool:
    return bool(region.stable(poly.coefficients(box.center[None, :]))[0])


def boundary_1d(
    poly: CharPoly, region: Region, box: ParameterBox, k_max: float = 100.0, n: int = 8193
) -> BoundaryResult:
    """Exact analysis of a one-parameter box: crossings, verdict and ``k*``."""
    c, h = box.center[0], box.half_width[0]
    big = box.scaled(k_max)
    if not _centre_stable(poly, region, box):
        crit = Crossing(box.center.copy(), "centre", complex("nan"), math.nan)
        res = BoundaryResult(
            box, False, 0.0, False, crit, notes=["the centre of the box is not Gamma-stable"]
        )
    else:
        left = segment_crossings(poly, region, [c], [big.lo[0]], n)
        right = segment_crossings(poly, region, [c], [big.hi[0]], n)
        near = [x[0] for x in (left, right) if x]
        crit = min(near, key=lambda x: abs(x.q[0] - c)) if near else None
        k = abs(crit.q[0] - c) / h if (crit is not None and h > 0) else math.inf
        if crit is not None and h == 0:
            k = math.inf if crit.q[0] != c else 0.0
        capped = crit is None
        res = BoundaryResult(box, k > 1, min(k, k_max), capped, crit)
    res.crossings = segment_crossings(poly, region, big.lo, big.hi, n)
    res.plane = box.names
    return res


def _affine_parts(poly: CharPoly) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    z = poly.coefficients(np.zeros((1, 2)))[0]
    return (
        z,
        poly.coefficients(np.array([[1.0, 0.0]]))[0] - z,
        poly.coefficients(np.array([[0.0, 1.0]]))[0] - z,
    )


def _line_k(box: ParameterBox, coef: np.ndarray) -> tuple[float, np.ndarray | None]:
    """Scaled distance from the centre to the line ``coef[0] + coef[1] q1 + coef[2] q2 = 0``
    and the nearest point of it (infinity-norm scaled by the half widths)."""
    w = coef[1:] * box.half_width
    denom = np.abs(w).sum()
    val = coef[0] + coef[1:] @ box.center
    if denom == 0:
        return math.inf, None
    k = abs(val) / denom
    q = box.center - np.sign(val) * k * np.sign(w) * box.half_width
    return float(k), q


def _root_radius(poly: CharPoly, box: ParameterBox) -> float:
    q = np.stack(np.meshgrid(*box.axes(9)), -1).reshape(-1, box.dim)
    r = np.abs(roots_batch(poly.coefficients(q)))
    r = r[np.isfinite(r)]
    return float(max(4.0 * r.max(initial=1.0), 10.0))


def boundary_2d(
    poly: CharPoly,
    region: Region,
    box: ParameterBox,
    *,
    view: float = 2.0,
    k_max: float = 100.0,
    n: int = 2000,
    lines: int = 201,
) -> BoundaryResult:
    """Boundary curves in the plane of a two-parameter box, the verdict and ``k*``.

    ``view`` scales the box for the window in which curves are kept; ``n`` is the number of
    boundary samples (affine case) and ``lines`` the number of grid lines per direction
    (other cases).
    """
    if box.dim != 2:
        raise BoxError(
            f"boundary curves in a plane need a box of two parameters, not {box.dim} "
            f"({', '.join(box.names)})"
        )
    window = box.scaled(max(view, 1.0))
    notes: list[str] = []
    curves: list[Curve] = []
    candidates: list[tuple[float, np.ndarray]] = []
    affine = poly.dependence() == "affine"
    if affine:
        p0, p1, p2 = _affine_parts(poly)
        k_pow = np.arange(poly.degree + 1)
        for sig in region.real_points():
            coef = np.array([np.polyval(p[::-1], sig) for p in (p0, p1, p2)])
            curves.append(Curve("real", _clip_line(coef, window)))
            k, q = _line_k(box, coef)
            if q is not None:
                candidates.append((k, q))
        lead = np.array([p0[-1], p1[-1], p2[-1]])
        if np.any(lead[1:] != 0):
            curves.append(Curve("infinite", _clip_line(lead, window)))
            k, q = _line_k(box, lead)
            if q is not None:
                candidates.append((k, q))
        radius = _root_radius(poly, window)
        for piece in region.boundary_pieces(radius, n):
            s = piece[np.abs(piece.imag) > 1e-12 * (1 + np.abs(piece))]
            if s.size == 0:
                continue
            pw = s[:, None] ** k_pow
            v0, v1, v2 = pw @ p0, pw @ p1, pw @ p2
            det = v1.real * v2.imag - v2.real * v1.imag
            with np.errstate(all="ignore"):
                q1 = (-v0.real * v2.imag + v2.real * v0.imag) / det
                q2 = (-v1.real * v0.imag + v0.real * v1.imag) / det
            pts = np.stack([q1, q2], 1)
            pts[~np.isfinite(pts).all(1)] = np.nan
            finite = np.isfinite(pts).all(1)
            if finite.any():
                ks = box.scale_of(pts[finite])
                j = int(np.argmin(ks))
                candidates.append((float(ks[j]), pts[finite][j]))
            curves.append(Curve("complex", _clip_points(pts, window)))
    else:
        notes.append(
            f"P is {poly.dependence()} in ({', '.join(box.names)}): boundary points are exact "
            f"crossings along {lines} grid lines per direction"
        )
        for kind, p in _line_scan(poly, region, window, lines, 513).items():
            if len(p):
                curves.append(Curve(kind, p, connected=False))
                candidates += [(float(k), q) for k, q in zip(box.scale_of(p), p)]
    res = _finish(poly, region, box, candidates, k_max if affine else max(view, 1.0))
    res.curves, res.plane = curves, box.names
    res.notes += notes
    return res


def _line_scan(
    poly: CharPoly, region: Region, window: ParameterBox, lines: int, n: int
) -> dict[str, np.ndarray]:
    """Exact crossings on ``lines`` grid lines per direction of a 2-D window, all at once:
    bracket sign changes of the Gamma margin (and of ``a_n``) on ``n`` points per line,
    then bisect every bracket together to machine precision."""
    lam = np.linspace(0.0, 1.0, n)
    qa, qb = [], []
    for axis in (0, 1):
        other = 1 - axis
        for v in np.linspace(window.lo[other], window.hi[other], lines):
            a, b = np.empty(2), np.empty(2)
            a[other] = b[other] = v
            a[axis], b[axis] = window.lo[axis], window.hi[axis]
            qa.append(a)
            qb.append(b)
    qa, qb = np.array(qa), np.array(qb)
    pts = (qa[:, None, :] + lam[None, :, None] * (qb - qa)[:, None, :]).reshape(-1, 2)
    c = poly.coefficients(pts)
    good = region.polynomial_margin(c)[0].reshape(len(qa), n) > 0
    lead = np.sign(c[:, -1]).reshape(len(qa), n)
    out = {}
    for kind, flag in (("infinite", lead > 0), ("finite", good)):
        change = flag[:, 1:] != flag[:, :-1]
        if kind == "finite":
            change &= (lead[:, 1:] == lead[:, :-1]) & (lead[:, 1:] != 0)
        li, k = np.nonzero(change)
        lo, hi = lam[k], lam[k + 1]
        a, d = qa[li], qb[li] - qa[li]
        f_lo = flag[li, k]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            cm = poly.coefficients(a + mid[:, None] * d)
            fm = cm[:, -1] > 0 if kind == "infinite" else region.polynomial_margin(cm)[0] > 0
            same = fm == f_lo
            lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
        q = a + (0.5 * (lo + hi))[:, None] * d
        if kind == "infinite":
            out["infinite"] = q
            continue
        roots = roots_batch(poly.coefficients(q))
        near = roots[np.arange(len(q)), np.argmin(np.abs(region.margin(roots)), axis=1)]
        real = np.abs(near.imag) <= 1e-7 * (1 + np.abs(near))
        out["real"], out["complex"] = q[real], q[~real]
    return out


def _finish(poly, region, box, candidates, k_cap) -> BoundaryResult:
    """Verdict and k* from candidate boundary points, each refined by an exact ray search."""
    if not _centre_stable(poly, region, box):
        crit = Crossing(box.center.copy(), "centre", complex("nan"), math.nan)
        return BoundaryResult(
            box, False, 0.0, False, crit, notes=["the centre of the box is not Gamma-stable"]
        )
    best_k, crit = math.inf, None
    for k, q in sorted(candidates, key=lambda kq: kq[0])[:8]:
        if not np.isfinite(k) or k > k_cap:
            continue
        target = box.center + 1.05 * (q - box.center)
        hits = segment_crossings(poly, region, box.center, target, 1025)
        if hits:
            kk = float(box.scale_of(hits[0].q)[0])
            if kk < best_k:
                best_k, crit = kk, hits[0]
    if crit is not None and box.dim == 2:
        best_k, crit = _refine_direction(poly, region, box, crit, best_k)
    capped = crit is None
    k_star = min(best_k, k_cap)
    return BoundaryResult(box, k_star > 1, k_star, capped, crit)


def _refine_direction(poly, region, box, crit, k0) -> tuple[float, Crossing]:
    """Minimise the scaled distance of the first crossing along a ray over the ray's
    direction (2-D): ``k*`` is the minimum over directions."""
    h = np.where(box.half_width > 0, box.half_width, 1.0)
    u = (crit.q - box.center) / h
    theta0 = math.atan2(u[1], u[0])
    best: list[tuple[float, Crossing]] = [(k0, crit)]

    def first_hit(theta: float) -> float:
        d = np.array([math.cos(theta), math.sin(theta)])
        d /= np.abs(d).max()
        hits = segment_crossings(poly, region, box.center, box.center + 1.5 * k0 * h * d, 513)
        if not hits:
            return math.inf
        k = float(box.scale_of(hits[0].q)[0])
        best.append((k, hits[0]))
        return k

    minimize_scalar(
        first_hit, bounds=(theta0 - 0.1, theta0 + 0.1), method="bounded", options={"xatol": 1e-12}
    )
    return min(best, key=lambda kc: kc[0])


def _clip_points(pts: np.ndarray, window: ParameterBox) -> np.ndarray:
    inside = np.all((pts >= window.lo) & (pts <= window.hi), axis=1)
    out = pts.copy()
    out[~inside] = np.nan
    return out


def _clip_line(coef: np.ndarray, window: ParameterBox) -> np.ndarray:
    """Two end points of the line ``coef . (1, q1, q2) = 0`` inside ``window``."""
    c0, c1, c2 = coef
    pts = []
    for x in (window.lo[0], window.hi[0]):
        if c2 != 0:
            pts.append((x, -(c0 + c1 * x) / c2))
    for y in (window.lo[1], window.hi[1]):
        if c1 != 0:
            pts.append((-(c0 + c2 * y) / c1, y))
    tol = 1e-12 * (1 + np.abs(window.hi - window.lo))
    p = [
        q
        for q in pts
        if np.all(np.asarray(q) >= window.lo - tol) and np.all(np.asarray(q) <= window.hi + tol)
    ]
    if len(p) < 2:
        return np.empty((0, 2))
    p = np.array(p)
    i, j = np.unravel_index(np.argmax(np.linalg.norm(p[:, None] - p[None], axis=-1)), (len(p),) * 2)
    return p[[i, j]]


def boundary_slices(
    poly: CharPoly,
    region: Region,
    box: ParameterBox,
    plane: tuple[str, str],
    fixed: Mapping[str, float] | None = None,
    **kwargs,
) -> BoundaryResult:
    """Boundary curves on the 2-D slice ``plane`` with the other parameters ``fixed``
    (default: the box centre)."""
    fixed = dict(fixed or {})
    plane = tuple(n for n in box.names if n in plane)
    for name, c in zip(box.names, box.center):
        if name not in plane:
            fixed.setdefault(name, float(c))
    sub = poly.restrict(fixed)
    idx = [box.names.index(p) for p in plane]
    sub_box = ParameterBox(tuple(plane), box.lo[idx], box.hi[idx])
    res = boundary_2d(sub, region, sub_box, **kwargs)
    res.fixed = fixed
    res.notes.append(
        "slice at "
        + ", ".join(f"{k} = {v:g}" for k, v in fixed.items())
        + ": the verdict and k* hold for this slice only"
    )
    return res
