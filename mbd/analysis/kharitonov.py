"""Vertex and edge results: Kharitonov's four polynomials and the edge theorem.

Theory and sources: docs/THEORY.md §13.6.

- Interval polynomials (each coefficient ranges over its own interval): Hurwitz on the
  whole family iff Kharitonov's four polynomials are Hurwitz.  When the coefficients are
  *correlated* through shared parameters, the interval hull over-bounds the family: four
  stable polynomials still prove robust stability, an unstable one proves nothing.
- Polytopes (coefficients affine in the parameters): Gamma-stable on the box iff stable
  on every edge of the box (the edge theorem; the box's edges contain the polytope's
  exposed edges), each edge checked exactly by :func:`~mbd.analysis.boundary.segment_crossings`.
- Multilinear or polynomial dependence: the image of the box is not a polytope and
  neither vertices nor edges are sufficient (a family can be stable on every edge and
  unstable inside); :func:`vertex_edge_test` says so and returns no verdict, so the
  caller uses the boundary method or a grid instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mbd.analysis.boundary import Crossing, segment_crossings
from mbd.analysis.box import ParameterBox
from mbd.analysis.polynomial import CharPoly, PolynomialError
from mbd.analysis.regions import Hurwitz, Region
from mbd.analysis.routh import hurwitz_stable

__all__ = ["VertexEdgeResult", "coefficient_bounds", "kharitonov_polynomials", "vertex_edge_test"]

# Kharitonov's sign patterns for a_0, a_1, a_2, a_3 (period 4): 0 = lower, 1 = upper bound
_PATTERNS = ((0, 0, 1, 1), (1, 1, 0, 0), (1, 0, 0, 1), (0, 1, 1, 0))


@dataclass
class VertexEdgeResult:
    """``stable`` is ``True``/``False`` when the test is conclusive, ``None`` otherwise;
    ``method`` says which result was used, ``notes`` why."""

    stable: bool | None
    method: str
    notes: list[str] = field(default_factory=list)
    polynomials: np.ndarray | None = None
    failing: Crossing | None = None


def kharitonov_polynomials(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Kharitonov's four polynomials (rows, ascending powers) of ``[lo_k, hi_k]`` bounds.

    Examples
    --------
    >>> kharitonov_polynomials(np.array([1.0, 2, 3, 4]), np.array([5.0, 6, 7, 8]))
    array([[1., 2., 7., 8.],
           [5., 6., 3., 4.],
           [5., 2., 3., 8.],
           [1., 6., 7., 4.]])
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    k = np.arange(lo.size) % 4
    return np.array([np.where(np.array(p)[k] == 1, hi, lo) for p in _PATTERNS])


def coefficient_bounds(poly: CharPoly, box: ParameterBox) -> tuple[np.ndarray, np.ndarray]:
    """Exact coefficient ranges over the box for affine or multilinear dependence (the
    extremes of a multilinear function lie at vertices)."""
    dep = poly.dependence()
    if dep not in ("affine", "multilinear"):
        raise PolynomialError(
            f"{poly.name}: coefficient bounds from the vertices of the box need an affine or "
            f"multilinear dependence on ({', '.join(box.names)}), not {dep}"
        )
    a = poly.coefficients(box.vertices())
    return a.min(axis=0), a.max(axis=0)


def vertex_edge_test(poly: CharPoly, region: Region, box: ParameterBox) -> VertexEdgeResult:
    """Kharitonov (Hurwitz, interval hull) then the edge theorem; inconclusive otherwise."""
    dep = poly.dependence()
    if dep in ("polynomial", "nonlinear"):
        return VertexEdgeResult(
            None,
            "none",
            [
                f"vertices and edges are not sufficient: the coefficients depend on "
                f"({', '.join(box.names)}) in a {dep} way, so the box maps to a curved set, "
                "not a polytope"
            ],
        )
    notes: list[str] = []
    if isinstance(region, Hurwitz):
        lo, hi = coefficient_bounds(poly, box)
        if lo[-1] <= 0 <= hi[-1]:
            notes.append("the leading coefficient interval contains 0: Kharitonov does not apply")
        else:
            k = kharitonov_polynomials(lo, hi)
            ok = hurwitz_stable(k)
            exact = dep == "affine" and poly.independent_coefficients()
            if ok.all():
                return VertexEdgeResult(
                    True,
                    "kharitonov",
                    [
                        "Kharitonov's four polynomials are Hurwitz"
                        + (
                            ""
                            if exact
                            else " (interval hull of correlated coefficients: sufficient)"
                        )
                    ],
                    k,
                )
            if exact:
                return VertexEdgeResult(
                    False,
                    "kharitonov",
                    [
                        f"Kharitonov polynomial K{int(np.flatnonzero(~ok)[0]) + 1} is not Hurwitz "
                        "(independent interval coefficients: the family is not robustly stable)"
                    ],
                    k,
                )
            notes.append(
                "a Kharitonov polynomial of the interval hull is unstable, but the coefficients "
                "are correlated, so this proves nothing: checking the edges"
            )
    if dep == "multilinear":
        notes.append(
            "vertices and edges are not sufficient: the dependence is multilinear (the mapping "
            "theorem only bounds the value set by the convex hull of the vertices' images)"
        )
        return VertexEdgeResult(None, "none", notes)
    for qa, qb in box.edges():
        hits = segment_crossings(poly, region, qa, qb, 1025)
        if hits:
            notes.append(f"edge {box.point(qa)} -> {box.point(qb)} crosses the boundary")
            return VertexEdgeResult(False, "edges", notes, failing=hits[0])
    ok = region.stable(poly.coefficients(box.vertices()[:1]))[0]
    notes.append(f"edge theorem: all {len(box.edges())} edges of the box checked exactly")
    return VertexEdgeResult(bool(ok), "edges", notes)
