"""Gamma regions: where the closed-loop roots must lie.

Theory and sources: docs/THEORY.md §13.3.

Each region offers

- :meth:`Region.margin`: a vectorised signed margin of root locations (positive inside,
  zero on the boundary, in units of ``s``);
- :meth:`Region.hurwitz_maps`: coefficient maps that turn "every root of ``P`` in the
  region" into "every mapped polynomial is Hurwitz", so that the vectorised Routh test
  (:mod:`mbd.analysis.routh`) gives verdicts without computing roots (``None`` where no
  such polynomial map exists: the hyperbola has its own root-free Sturm test of the
  mapped boundary polynomial, :func:`hyperbola_stable_columns`);
- :meth:`Region.rational_boundary`: the upper half of the boundary of a region
  ``Gamma'`` inside ``Gamma`` as curves with rational coefficients (``Gamma' = Gamma``
  when the region's data are rational), and :meth:`Region.exact_inside`, an exact test
  of one polynomial with rational coefficients for ``Gamma'``: the certified zero
  exclusion of :mod:`mbd.analysis.certificate` proves ``Gamma'``-stability, which is
  ``Gamma``-stability;
- :meth:`Region.disc_outside`: whether a disc around a point lies outside the region, in
  interval arithmetic (certified witnesses, :mod:`mbd.analysis.witness`);
- :meth:`Region.boundary_pieces`: a parametrisation of the upper half of the boundary
  (the region is symmetric about the real axis), used by the parameter space method and
  by zero exclusion;
- :meth:`Region.real_points`: where the boundary meets the real axis (real-root
  boundary).

Continuous-time regions must lie in the open left half plane; :class:`UnitDisc` is the
region for discrete-time loops.  ``Hurwitz() & Disc(2.0)`` intersects regions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property, lru_cache
from math import comb

import numpy as np
from mpmath import iv

from mbd.analysis.exact import (
    Gaussian,
    disc_map,
    hyperbola_inside,
    routh_exact,
    sector_map,
    shift,
)
from mbd.analysis.intervals import bounds, interval, precision
from mbd.analysis.root_inclusion import all_roots_discs
from mbd.analysis.routh import hurwitz_stable_columns
from mbd.system import ModelError

__all__ = [
    "Disc",
    "HalfPlane",
    "Hurwitz",
    "Hyperbola",
    "Intersection",
    "RationalCurve",
    "Region",
    "RegionError",
    "Sector",
    "UnitDisc",
    "gamma_region",
    "hyperbola_stable_columns",
    "roots_batch",
]


#: A rational curve ``(N, D)``: complex rational coefficients of ``N(t)`` and ``D(t)``.
RationalCurve = tuple[list[Gaussian], list[Gaussian]]

_ONE = Fraction(1)
_ZERO = Fraction(0)


class RegionError(ModelError):
    """A Gamma region that is ill-defined or does not lie in the left half plane."""


def roots_batch(a: np.ndarray) -> np.ndarray:
    """Roots of many polynomials at once (batched companion eigenvalues).

    ``a`` has shape ``(N, n + 1)`` (ascending powers); rows whose leading coefficient is
    zero or not finite give roots ``nan`` (an infinite root: the degree dropped).
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    n = a.shape[1] - 1
    lead = a[:, -1]
    bad = ~np.isfinite(a).all(axis=1) | (lead == 0)
    safe = np.where(bad, 1.0, lead)
    comp = np.zeros((a.shape[0], n, n))
    comp[:, 0, :] = -a[:, n - 1 :: -1] / safe[:, None]
    if n > 1:
        idx = np.arange(n - 1)
        comp[:, idx + 1, idx] = 1.0
    comp[bad] = 0.0
    r = np.linalg.eigvals(comp).astype(complex)
    r[bad] = np.nan
    return r


class Region:
    """Base class of Gamma regions (symmetric about the real axis)."""

    discrete: bool = False

    def margin(self, s: np.ndarray) -> np.ndarray:
        """Signed margin of points ``s``: positive inside, zero on the boundary."""
        raise NotImplementedError

    def hurwitz_maps(self, c: np.ndarray) -> list[np.ndarray] | None:
        """Coefficient arrays (by power, ``c[k]`` multiplies ``s**k``, shape ``(n + 1, N)``)
        of polynomials that are all Hurwitz iff every root of ``P`` is inside."""
        return None

    def boundary_pieces(self, radius: float, n: int = 400) -> list[np.ndarray]:
        """Upper-half boundary points with ``|s| <= radius``, one array per smooth piece."""
        raise NotImplementedError

    def real_points(self) -> list[float]:
        """Points where the boundary crosses the real axis."""
        raise NotImplementedError

    def rational_boundary(self, scale: Fraction = Fraction(1)) -> list[RationalCurve]:
        """The upper half of the boundary of a region ``Gamma'`` inside this one
        (``Gamma' = Gamma`` where the boundary has rational data: :class:`Hurwitz`,
        :class:`HalfPlane`, :class:`Disc`; a rational direction or asymptote within
        ``1e-15`` of the true one, on the inner side, for :class:`Sector` and
        :class:`Hyperbola`) as rational curves ``s(t) = N(t) / D(t)``, ``t`` in ``[0, 1]``:
        pairs of complex rational coefficient lists (ascending powers of ``t``) with
        ``D(t) != 0`` on ``[0, 1)``; an unbounded piece has ``D(1) = 0`` (its end at
        infinity).  ``scale`` sets the frequency reached at ``t = 1/2`` on unbounded
        pieces.  Proofs are made for ``Gamma'``, which proves them for ``Gamma``; an
        :class:`Intersection` has none of its own (each part is certified on its own
        boundary)."""
        raise NotImplementedError

    def boundary_curves(self, scale: float = 1.0) -> list[tuple[np.ndarray, np.ndarray]]:
        """:meth:`rational_boundary` as complex float arrays (the certificate's search)."""

        def as_array(p: list[Gaussian]) -> np.ndarray:
            return np.array([complex(float(re), float(im)) for re, im in p])

        return [(as_array(n), as_array(d)) for n, d in self.rational_boundary(Fraction(scale))]

    def exact_inside(self, coeffs: list[Fraction]) -> bool:
        """Every root of the polynomial with these exact rational coefficients (ascending)
        inside the region ``Gamma'`` of :meth:`rational_boundary`?  A proof: exact
        integer arithmetic (Routh's test of a mapped polynomial, Sturm's theorem) or
        Gerschgorin discs of all roots in interval arithmetic
        (:func:`~mbd.analysis.root_inclusion.all_roots_discs`); ``False`` also when it
        cannot be decided (no proof)."""
        raise NotImplementedError

    def margin_interval(self, x, y):
        """:meth:`margin` of the point ``x + j y`` in interval arithmetic (``mpmath.iv``
        intervals in and out): its upper end is a rigorous bound."""
        raise NotImplementedError

    def lipschitz_interval(self):
        """An interval whose upper end bounds the Lipschitz constant of :meth:`margin`
        (1: the margins are distances to the boundary, except the hyperbola's)."""
        return interval(1)

    def disc_outside(self, re: Fraction, im: Fraction, rho: Fraction) -> bool:
        """Is every point of the closed disc ``|s - (re + j im)| <= rho`` outside the
        region?  Rigorous: the upper end of the margin's enclosure at the centre plus the
        Lipschitz bound times ``rho`` is below 0."""
        with precision():
            m = self.margin_interval(interval(re), interval(im))
            return bool(m + self.lipschitz_interval() * interval(rho) < 0)

    def describe(self) -> str:
        raise NotImplementedError

    def __and__(self, other: Region) -> Intersection:
        mine = self.parts if isinstance(self, Intersection) else (self,)
        theirs = other.parts if isinstance(other, Intersection) else (other,)
        return Intersection(mine + theirs)

    # ---------------------------------------------------------------- verdicts
    def polynomial_margin(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per polynomial: the smallest root margin and that root (``-inf``/``nan`` on a
        degree drop)."""
        r = roots_batch(a)
        m = self.margin(r)
        m = np.where(np.isnan(m), -np.inf, m)
        k = np.argmin(m, axis=1)
        rows = np.arange(r.shape[0])
        return m[rows, k], r[rows, k]

    def stable(self, a: np.ndarray) -> np.ndarray:
        """Gamma-stability verdict per coefficient row (vectorised, root-free if possible)."""
        a = np.atleast_2d(np.asarray(a, dtype=float))
        return self.stable_columns(a.T)

    def stable_columns(self, c: np.ndarray) -> np.ndarray:
        """Verdicts for coefficients by power (``c[k]`` multiplies ``s**k``)."""
        maps = self.hurwitz_maps(c)
        if maps is None:
            return self.polynomial_margin(np.asarray(c).T)[0] > 0
        ok = np.ones(c.shape[1], dtype=bool)
        for b in maps:
            ok &= hurwitz_stable_columns(b)
        return ok

    def check_left_half_plane(self) -> None:
        """Raise :class:`RegionError` unless the region lies in the open left half plane."""
        if self.discrete:
            return
        probe = np.array([0.0, 1e-9, 1.0, 1e3, 1e6]) * 1j
        far = np.array([1e-6, 1.0, 1e3, 1e6])
        pts = np.concatenate([probe, far, far + 1j * far])
        if np.any(self.margin(pts) > 0):
            raise RegionError(
                f"Gamma region {self.describe()} reaches into the right half plane; "
                "intersect it with the Hurwitz half plane, a shifted half plane (sigma) or a "
                "damping sector (zeta) (continuous-time regions must lie in the left half plane)"
            )


def _shift_matrix(n: int, sigma: float) -> np.ndarray:
    """T with ``b = T @ c``: coefficients of ``P(w - sigma)`` from those of ``P(s)``."""
    t = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        for j in range(k + 1):
            t[j, k] = comb(k, j) * (-sigma) ** (k - j)
    return t


def _disc_matrix(n: int, radius: float) -> np.ndarray:
    """M with ``b = M @ c``: ``(1 - w)**n P(R (1 + w)/(1 - w))``, Hurwitz iff roots in
    ``|s| < R``."""
    m = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        poly = np.polynomial.polynomial.polymul(
            np.polynomial.polynomial.polypow([1.0, 1.0], k),
            np.polynomial.polynomial.polypow([1.0, -1.0], n - k),
        )
        m[: len(poly), k] = poly * radius**k
    return m


@dataclass(frozen=True)
class Hurwitz(Region):
    """The open left half plane ``Re s < 0``."""

    def margin(self, s):
        return -np.real(s)

    def hurwitz_maps(self, c):
        return [c]

    def boundary_pieces(self, radius, n=400):
        return [1j * _radial(radius, n)]

    def real_points(self):
        return [0.0]

    def rational_boundary(self, scale=_ONE):
        # s = j w, w = scale t / (1 - t) in [0, inf]
        return [([(_ZERO, _ZERO), (_ZERO, scale)], [(_ONE, _ZERO), (-_ONE, _ZERO)])]

    def exact_inside(self, coeffs):
        return routh_exact(coeffs)

    def margin_interval(self, x, y):
        return -x

    def describe(self):
        return "Hurwitz (Re s < 0)"


@dataclass(frozen=True)
class HalfPlane(Region):
    """Minimum decay: ``Re s < -sigma`` with ``sigma >= 0``."""

    sigma: float

    def __post_init__(self):
        if not (math.isfinite(self.sigma) and self.sigma >= 0):
            raise RegionError(
                f"shifted half plane sigma = {self.sigma}: the region Re s < -sigma must lie in "
                "the left half plane, so sigma must be a finite number >= 0"
            )

    def margin(self, s):
        return -np.real(s) - self.sigma

    def hurwitz_maps(self, c):
        return [_shift_matrix(c.shape[0] - 1, self.sigma) @ c]

    def boundary_pieces(self, radius, n=400):
        return [-self.sigma + 1j * _radial(radius, n)]

    def real_points(self):
        return [-self.sigma]

    def rational_boundary(self, scale=_ONE):
        # s = -sigma + j w, w = scale t / (1 - t)
        sigma = Fraction(self.sigma)
        return [([(-sigma, _ZERO), (sigma, scale)], [(_ONE, _ZERO), (-_ONE, _ZERO)])]

    def exact_inside(self, coeffs):
        return routh_exact(shift(coeffs, Fraction(self.sigma)))

    def margin_interval(self, x, y):
        return -x - interval(Fraction(self.sigma))

    def describe(self):
        return f"half plane Re s < -{self.sigma:g}"


@dataclass(frozen=True)
class Sector(Region):
    """Minimum damping: ``|arg(-s)| < arccos(zeta)``, ``0 < zeta < 1``."""

    zeta: float

    def __post_init__(self):
        if not (math.isfinite(self.zeta) and 0 < self.zeta < 1):
            raise RegionError(
                f"damping sector zeta = {self.zeta}: it needs 0 < zeta < 1 "
                "(zeta <= 0 is not in the left half plane; use the Hurwitz region for zeta = 0)"
            )

    @property
    def theta(self) -> float:
        return math.acos(self.zeta)

    def margin(self, s):
        return -np.real(s) * math.sin(self.theta) - np.abs(np.imag(s)) * self.zeta

    def hurwitz_maps(self, c):
        # P(w e^{-j alpha}) times its conjugate: sum_{i+j=k} a_i a_j cos(alpha (i - j))
        n = c.shape[0] - 1
        alpha = math.pi / 2 - self.theta
        prod = np.zeros((2 * n + 1, c.shape[1]))
        for i in range(n + 1):
            prod[2 * i] += c[i] * c[i]
            for j in range(i + 1, n + 1):
                prod[i + j] += (2 * math.cos(alpha * (j - i))) * (c[i] * c[j])
        return [prod]

    def boundary_pieces(self, radius, n=400):
        return [_radial(radius, n) * np.exp(1j * (math.pi - self.theta))]

    def real_points(self):
        return [0.0]

    @cached_property
    def rational_direction(self) -> tuple[Fraction, Fraction]:
        """``(cos theta', sin theta')``, a rational point of the unit circle with
        ``theta - 1e-15 < theta' <= theta`` (exactly checked): the sector of ``theta'``
        lies inside this one.  From a float ``m`` just below ``tan(theta/2)``
        (:func:`_rational_below`): ``((1 - m^2), 2 m) / (1 + m^2)`` (the rational
        parametrisation of the circle)."""
        zeta = Fraction(self.zeta)
        m = _rational_below(
            math.sqrt((1 - self.zeta) / (1 + self.zeta)),  # tan(theta / 2), rounded
            # cos theta' = (1 - m^2) / (1 + m^2) >= zeta = cos theta, i.e. theta' <= theta
            lambda m: m > 0 and 1 - m * m >= zeta * (1 + m * m),
        )
        if m is None:
            raise RegionError(
                f"damping sector zeta = {self.zeta}: no rational inner direction found"
            )
        return (1 - m * m) / (1 + m * m), 2 * m / (1 + m * m)

    def rational_boundary(self, scale=_ONE):
        # s = r e^{j (pi - theta')}, r = scale t / (1 - t)
        c, s = self.rational_direction
        return [([(_ZERO, _ZERO), (-scale * c, scale * s)], [(_ONE, _ZERO), (-_ONE, _ZERO)])]

    def exact_inside(self, coeffs):
        # low degree: the exact Routh test of the product map; higher: Gerschgorin discs
        # of all roots inside the inner sector first (its cost grows far slower)
        c, s = self.rational_direction
        if len(coeffs) - 1 <= CHEAP_DEGREE:
            return routh_exact(sector_map(coeffs, c, s))
        if _discs_inside(coeffs, lambda x, y: -x * interval(s) - abs(y) * interval(c)):
            return True
        if len(coeffs) - 1 <= ALGEBRAIC_DEGREE:
            return routh_exact(sector_map(coeffs, c, s))
        return False

    def margin_interval(self, x, y):
        zeta = interval(Fraction(self.zeta))
        return -x * iv.sqrt(1 - zeta * zeta) - abs(y) * zeta

    def describe(self):
        return f"damping sector zeta > {self.zeta:g}"


@dataclass(frozen=True)
class Disc(Region):
    """Maximum bandwidth: ``|s| < radius`` (not in the left half plane on its own)."""

    radius: float

    def __post_init__(self):
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise RegionError(f"disc radius = {self.radius}: the circle radius must be > 0")

    def margin(self, s):
        return self.radius - np.abs(s)

    def hurwitz_maps(self, c):
        return [_disc_matrix(c.shape[0] - 1, self.radius) @ c]

    def boundary_pieces(self, radius, n=400):
        return [self.radius * np.exp(1j * np.linspace(0.0, math.pi, n))]

    def real_points(self):
        return [self.radius, -self.radius]

    def rational_boundary(self, scale=_ONE):
        # s = R (1 + j tau) / (1 - j tau), tau = t / (1 - t): the upper semicircle R -> -R
        r = Fraction(self.radius)
        return [([(r, _ZERO), (-r, r)], [(_ONE, _ZERO), (-_ONE, -_ONE)])]

    def exact_inside(self, coeffs):
        return routh_exact(disc_map(coeffs, Fraction(self.radius)))

    def margin_interval(self, x, y):
        return interval(Fraction(self.radius)) - iv.sqrt(x * x + y * y)

    def describe(self):
        return f"disc |s| < {self.radius:g}"


@dataclass(frozen=True)
class UnitDisc(Disc):
    """Discrete-time stability: ``|z| < 1``."""

    radius: float = 1.0
    discrete: bool = True

    def __post_init__(self):
        if not (math.isfinite(self.radius) and 0 < self.radius <= 1):
            raise RegionError(
                f"disc radius = {self.radius}: a discrete-time region must lie in the unit disc, "
                "so 0 < radius <= 1"
            )

    def describe(self):
        if self.radius == 1:
            return "unit disc |z| < 1 (discrete time)"
        return f"disc |z| < {self.radius:g} (discrete time)"


@dataclass(frozen=True)
class Hyperbola(Region):
    """Left of the hyperbola branch with vertex ``-sigma`` and asymptotes of damping
    ``zeta``: ``x < 0`` and ``x**2/sigma**2 - y**2/(sigma tan(arccos zeta))**2 > 1``."""

    sigma: float
    zeta: float

    def __post_init__(self):
        if not (math.isfinite(self.sigma) and self.sigma > 0):
            raise RegionError(
                f"hyperbola sigma = {self.sigma}, zeta = {self.zeta}: sigma must be > 0"
            )
        if not (math.isfinite(self.zeta) and 0 < self.zeta < 1):
            raise RegionError(
                f"hyperbola sigma = {self.sigma}, zeta = {self.zeta}: zeta must be in (0, 1)"
            )

    @property
    def b(self) -> float:
        return self.sigma * math.sqrt(1 - self.zeta**2) / self.zeta

    def margin(self, s):
        x, y = np.real(s), np.imag(s)
        return -x - self.sigma * np.sqrt(1 + (y / self.b) ** 2)

    def boundary_pieces(self, radius, n=400):
        tmax = math.asinh(max(radius, self.sigma) / min(self.sigma, self.b)) + 1e-9
        t = np.linspace(0.0, tmax, n)
        s = -self.sigma * np.cosh(t) + 1j * self.b * np.sinh(t)
        return [s[np.abs(s) <= max(radius, self.sigma)]]

    def real_points(self):
        return [-self.sigma]

    def stable_columns(self, c):
        """Root-free verdicts: the Sturm (Routh-type) test of the mapped boundary
        polynomial, :func:`hyperbola_stable_columns`."""
        return hyperbola_stable_columns(c, self.sigma, self.b, self.theta)

    @property
    def theta(self) -> float:
        """Angle of the asymptotes from the negative real axis, ``arccos(zeta)``."""
        return math.acos(self.zeta)

    @cached_property
    def rational_b(self) -> Fraction:
        """A float ``b' <= b`` within ``1e-15`` relative (exactly checked,
        :func:`_rational_below`): the hyperbola
        with the half axes ``sigma, b'`` lies inside this one (``y^2 / b'^2 >= y^2 / b^2``).
        ``b' != sigma`` so that the asymptote angle is never ``pi / 4``, where the Sturm
        count's expected value would sit on a multiple of 1/2."""
        sigma, zeta = Fraction(self.sigma), Fraction(self.zeta)
        b = _rational_below(
            self.b,
            # b'^2 zeta^2 <= sigma^2 (1 - zeta^2), i.e. b' <= sigma sqrt(1 - zeta^2) / zeta
            lambda b: b > 0 and b != sigma and b * b * zeta * zeta <= sigma**2 * (1 - zeta**2),
        )
        if b is None:
            raise RegionError(
                f"hyperbola sigma = {self.sigma}, zeta = {self.zeta}: no rational inner axis found"
            )
        return b

    def rational_boundary(self, scale=_ONE):
        # cosh = (1 + u^2) / (1 - u^2), sinh = 2 u / (1 - u^2): the upper branch, u in [0, 1]
        sig, b = Fraction(self.sigma), self.rational_b
        return [
            (
                [(-sig, _ZERO), (_ZERO, 2 * b), (-sig, _ZERO)],
                [(_ONE, _ZERO), (_ZERO, _ZERO), (-_ONE, _ZERO)],
            )
        ]

    def exact_inside(self, coeffs):
        # as for the sector: Sturm's count in integers, or Gerschgorin discs first
        sigma, b = Fraction(self.sigma), self.rational_b
        if len(coeffs) - 1 <= CHEAP_DEGREE:
            return bool(hyperbola_inside(coeffs, sigma, b))
        if _discs_inside(
            coeffs,
            lambda x, y: -x - interval(sigma) * iv.sqrt(1 + (y / interval(b)) ** 2),
            lambda: iv.sqrt(1 + interval(sigma * sigma / (b * b))),
        ):
            return True
        if len(coeffs) - 1 <= ALGEBRAIC_DEGREE:
            return bool(hyperbola_inside(coeffs, Fraction(self.sigma), self.rational_b))
        return False

    def margin_interval(self, x, y):
        sigma, zeta = interval(Fraction(self.sigma)), interval(Fraction(self.zeta))
        b = sigma * iv.sqrt(1 - zeta * zeta) / zeta
        return -x - sigma * iv.sqrt(1 + (y / b) ** 2)

    def lipschitz_interval(self):
        """``sqrt(1 + sigma^2 / b^2) = 1 / sqrt(1 - zeta^2)``: the slope of
        ``sigma sqrt(1 + y^2 / b^2)`` in ``y`` is at most ``sigma / b``."""
        zeta = interval(Fraction(self.zeta))
        return 1 / iv.sqrt(1 - zeta * zeta)

    def describe(self):
        return f"hyperbola (vertex -{self.sigma:g}, zeta {self.zeta:g})"


@dataclass(frozen=True)
class Intersection(Region):
    """Every root inside each of ``parts``."""

    parts: tuple[Region, ...]

    def __post_init__(self):
        kinds = {p.discrete for p in self.parts}
        if len(kinds) > 1:
            raise RegionError("cannot intersect a discrete-time and a continuous-time region")

    @property
    def discrete(self) -> bool:  # type: ignore[override]
        return self.parts[0].discrete

    def margin(self, s):
        return np.min(np.stack([p.margin(s) for p in self.parts]), axis=0)

    def hurwitz_maps(self, c):
        out = []
        for p in self.parts:
            maps = p.hurwitz_maps(c)
            if maps is None:
                return None
            out += maps
        return out

    def stable_columns(self, c):
        ok = np.ones(np.asarray(c).shape[1], dtype=bool)
        for p in self.parts:
            ok &= p.stable_columns(c)
        return ok

    def exact_inside(self, coeffs):
        return all(p.exact_inside(coeffs) for p in self.parts)

    def disc_outside(self, re, im, rho):
        # outside the intersection as soon as outside one part
        return any(p.disc_outside(re, im, rho) for p in self.parts)

    def boundary_pieces(self, radius, n=400):
        out = []
        for p in self.parts:
            others = [o for o in self.parts if o is not p]
            for piece in p.boundary_pieces(radius, n):
                keep = np.all([o.margin(piece) >= -1e-9 * (1 + np.abs(piece)) for o in others], 0)
                out += [seg for seg in _runs(piece, keep) if len(seg) > 1]
        return out

    def real_points(self):
        pts = [x for p in self.parts for x in p.real_points()]
        return [x for x in pts if self.margin(np.array([x]))[0] >= -1e-9 * (1 + abs(x))]

    def describe(self):
        return " and ".join(p.describe() for p in self.parts)


def _rational_below(x: float, accept) -> Fraction | None:
    """The largest float at most a few ulps below ``x`` that the exact condition
    ``accept`` takes, as the rational it is (``None`` if none within 64 ulps)."""
    for _ in range(64):
        if accept(Fraction(x)):
            return Fraction(x)
        x = math.nextafter(x, -math.inf)
    return None


#: The exact algebraic tests of the sector and the hyperbola (integer Routh of the
#: degree-2n product map, Sturm's sequence) decide alone up to ``CHEAP_DEGREE``
#: (milliseconds), after Gerschgorin discs up to ``ALGEBRAIC_DEGREE`` (seconds), and not
#: above it (minutes): there only the discs decide.
CHEAP_DEGREE = 8
ALGEBRAIC_DEGREE = 16


def _discs_inside(coeffs: list[Fraction], margin, lipschitz=None) -> bool:
    """Do the Gerschgorin discs of all roots (:func:`~mbd.analysis.root_inclusion.
    all_roots_discs`) lie inside the region of the interval ``margin(x, y)`` with the
    Lipschitz bound ``lipschitz()`` (1 by default)?  Intervals are built inside, at the
    working precision of :func:`~mbd.analysis.intervals.precision`."""
    for refine in (False, True):  # discs from doubles first; 200-bit ones if too wide
        discs = all_roots_discs(coeffs, refine)
        if discs is None:
            continue
        with precision():
            slope = interval(1) if lipschitz is None else lipschitz()
            if all(_inside(margin, slope, disc) for disc in discs):
                return True
    return False


def _inside(margin, slope, disc) -> bool:
    re, im, rho = disc
    low = bounds(margin(interval(re), interval(im)) - slope * interval(rho))
    return low is not None and low[0] > 0


@lru_cache(maxsize=32)
def _hyperbola_maps(n: int, sigma: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Matrices from ``a`` (ascending) to the ascending coefficients in ``v = u**2`` of
    ``Re G`` and ``Im G / u``, ``G(u) = (1 - u^2)^n P(s(u))`` on the upper branch."""
    pp = np.polynomial.polynomial
    num, den = np.array([-sigma, 2j * b, -sigma]), np.array([1.0, 0.0, -1.0])
    re = np.zeros((n + 1, n + 1))
    im = np.zeros((n, n + 1))
    for k in range(n + 1):
        g = np.zeros(2 * n + 1, complex)
        term = pp.polymul(pp.polypow(num, k), pp.polypow(den, n - k))
        g[: len(term)] = term
        re[:, k] = g[0::2].real
        im[:, k] = g[1::2].imag
    return re, im


def hyperbola_stable_columns(c: np.ndarray, sigma: float, b: float, theta: float) -> np.ndarray:
    """All roots left of the hyperbola branch ``x^2/sigma^2 - y^2/b^2 = 1``, ``x < 0``?

    Coefficients by power (``c[k]`` multiplies ``s**k``, shape ``(n + 1, N)``).  The upper
    branch is ``s(u) = (-sigma (1 + u^2) + 2 j b u) / (1 - u^2)``, ``u`` in ``[0, 1)``, and
    ``G(u) = (1 - u^2)^n P(s(u)) = R(u^2) + j u I(u^2)``.  By the argument principle all
    ``n`` roots lie inside iff ``G`` has no zero on the branch and its argument grows by
    ``n (pi - theta)`` from ``u = 0`` to ``1`` (the arc at infinity adds ``2 n theta``).
    With ``P(-sigma) > 0`` and ``P'(-sigma) > 0`` (``a_n > 0``, both necessary) the
    argument starts at 0 increasing, and the growth is fixed by the net number of its
    crossings of multiples of pi, the Cauchy index of ``R / I`` on ``(0, 1)``, which the
    Sturm sequence of ``I, R`` counts without roots (Sturm's theorem; F. R. Gantmacher,
    *The Theory of Matrices* II, Ch. XV, Sec. 2).  This is the Routh scheme of the mapped
    polynomial: Routh's test is the same count for the imaginary axis.  A remainder
    sequence that is not normal (a vanishing leading coefficient) gives ``False``.
    """
    c = np.asarray(c, dtype=float)
    out = np.empty(c.shape[1], dtype=bool)
    for start in range(0, c.shape[1], _STURM_BLOCK):  # blocks whose rows stay in cache
        block = c[:, start : start + _STURM_BLOCK]
        out[start : start + _STURM_BLOCK] = _hyperbola_block(block, sigma, b, theta)
    return out


_STURM_BLOCK = 1 << 12


def _hyperbola_block(c: np.ndarray, sigma: float, b: float, theta: float) -> np.ndarray:
    n = c.shape[0] - 1
    lead = c[-1]
    ok = np.isfinite(c).all(axis=0) & (lead != 0)
    c = np.where(lead < 0, -c, c)
    re, im = _hyperbola_maps(n, sigma, b)
    r, i = re @ c, im @ c  # ascending in v
    ok &= (r[0] > 0) & (i[0] > 0)
    # Sturm sequence f0 = I, f1 = R, f_{k+1} = -rem(f_{k-1}, f_k), in descending powers
    seq = [_trim(i[::-1]), _trim(r[::-1])]
    with np.errstate(all="ignore"):
        while seq[-1].shape[0] > 1:
            prev, cur = seq[-2], seq[-1]
            if prev.shape[0] < cur.shape[0]:
                nxt = -prev
            else:
                rem = prev.copy()
                while rem.shape[0] >= cur.shape[0]:
                    q = rem[0] / cur[0]
                    pad = rem.shape[0] - cur.shape[0]
                    rem = rem[1:] - (q * np.concatenate([cur, np.zeros((pad, cur.shape[1]))]))[1:]
                nxt = -rem
                scale = np.abs(prev).max(axis=0)
                ok &= np.abs(nxt[0]) > 1e-12 * scale  # normal sequence: degree drops by 1
            seq.append(nxt)
    at0 = np.array([f[-1] for f in seq])
    at1 = np.array([_sign_left_of_one(f) for f in seq])
    ok &= np.all(at1 != 0, axis=0)
    # the argument ends at n (pi - theta): the crossings of multiples of pi before it
    # follow from the side the curve arrives from (the sign of I just left of u = 1)
    x = n * (math.pi - theta) / math.pi
    whole = math.floor(x)
    expected = np.where(at1[0] == (-1) ** whole, whole, whole - 1 if x - whole < 0.5 else whole + 1)
    count = _sign_changes(at0) - _sign_changes(at1)
    return ok & (count == expected)


def _sign_left_of_one(p: np.ndarray) -> np.ndarray:
    """Sign of polynomials (descending rows) just left of 1: of the value, or where that
    vanishes to rounding, of minus the derivative (0: undecided)."""
    powers = np.arange(p.shape[0] - 1, -1, -1)[:, None]
    scale = np.abs(p).sum(axis=0)
    value = p.sum(axis=0)
    slope = (powers * p).sum(axis=0)
    tiny = 1e-12 * scale
    out = np.where(np.abs(value) > tiny, np.sign(value), -np.sign(slope))
    return np.where((np.abs(value) <= tiny) & (np.abs(slope) <= tiny), 0.0, out)


def _trim(p: np.ndarray) -> np.ndarray:
    """Drop leading rows that are zero for every polynomial (exact structural zeros)."""
    k = 0
    while k < p.shape[0] - 1 and not np.any(p[k]):
        k += 1
    return p[k:]


def _sign_changes(values: np.ndarray) -> np.ndarray:
    """Sign changes down the rows of ``values`` per column, zeros skipped."""
    s = np.sign(values)
    out = np.zeros(values.shape[1], dtype=int)
    last = np.zeros(values.shape[1])
    for row in s:
        nz = row != 0
        out += (nz & (last != 0) & (row != last)).astype(int)
        last = np.where(nz, row, last)
    return out


def _radial(radius: float, n: int) -> np.ndarray:
    """0 and ``n - 1`` points up to ``radius``, dense near 0 and log-spaced far out."""
    lo = max(radius * 1e-4, 1e-9)
    return np.concatenate([[0.0], np.geomspace(lo, radius, n - 1)])


def _runs(points: np.ndarray, keep: np.ndarray) -> list[np.ndarray]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(int), [0]])))
    return [points[a:b] for a, b in zip(edges[0::2], edges[1::2])]


def gamma_region(
    *,
    hurwitz: bool = False,
    sigma: float | None = None,
    zeta: float | None = None,
    radius: float | None = None,
    hyperbola: tuple[float, float] | None = None,
    discrete: bool = False,
) -> Region:
    """Build (and validate) the region from the command-line style options.

    With no option the region is Hurwitz (or the unit disc when ``discrete``).
    """
    if discrete:
        if hurwitz or sigma is not None or zeta is not None or hyperbola is not None:
            raise RegionError(
                "a discrete-time polynomial uses the unit disc (optionally of radius < 1); "
                "hurwitz, sigma, zeta and hyperbola are continuous-time regions"
            )
        region: Region = UnitDisc() if radius is None else UnitDisc(radius)
        return region
    parts: list[Region] = []
    if hurwitz:
        parts.append(Hurwitz())
    if sigma is not None:
        parts.append(HalfPlane(sigma))
    if zeta is not None:
        parts.append(Sector(zeta))
    if hyperbola is not None:
        parts.append(Hyperbola(*hyperbola))
    if radius is not None:
        parts.append(Disc(radius))
    if not parts:
        parts.append(Hurwitz())
    region = parts[0] if len(parts) == 1 else Intersection(tuple(parts))
    region.check_left_half_plane()
    return region
