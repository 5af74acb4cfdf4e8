"""Shortest paths of cars with a minimum turning radius: Dubins and Reeds-Shepp.

Theory and sources: docs/THEORY.md §11.1-11.2.

A path is a sequence of segments: ``L`` (turn left), ``R`` (turn right) on a circle of
radius ``rho``, or ``S`` (straight), each with a signed arc length (negative: driven in
reverse).  Two planners:

- :func:`dubins_path` (forward only; L. E. Dubins, Amer. J. Math. 79, 1957): the shortest
  of the six words ``LSL, LSR, RSL, RSR, RLR, LRL``, built geometrically from the turning
  circles of start and goal (outer and inner common tangents for CSC, a third circle
  tangent to both for CCC).
- :func:`reeds_shepp_path` (forward and reverse; J. A. Reeds and L. A. Shepp, Pacific J.
  Math. 145(2), 1990): the 48 words arise from nine base words by time-flip (drive the
  word backwards), reflection (swap L and R) and reversal (read it end to start); the
  base words' closed-form solutions are the paper's formulas 8.1-8.11: CSC (8.1 and
  8.2, 8 words), C|C|C, C|CC and CC|C (8.3 and its reversal, 12 words), CC_u|C_uC
  (8.7, 4), C|C_uC_u|C (8.8, 4), C|C_pi/2SC (8.9 and 8.10, 8), its reversal
  CSC_pi/2|C (8), and C|C_pi/2SC_pi/2|C (8.11, 4).

:meth:`Path.trajectory` turns a path into a timed reference
(:class:`~mbd.models.vehicles.trajectories.ReferenceTrajectory`) at constant speed for
the tracking controllers of :mod:`mbd.models.vehicles.tracking`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from mbd.models.vehicles.trajectories import ReferenceTrajectory, ReferenceTrajectoryError

__all__ = [
    "DUBINS_WORDS",
    "Path",
    "Segment",
    "dubins_candidates",
    "dubins_path",
    "reeds_shepp_candidates",
    "reeds_shepp_path",
]

Pose = tuple[float, float, float]
DUBINS_WORDS = ("LSL", "LSR", "RSL", "RSR", "RLR", "LRL")
_TOL = 1e-10
_HALF_PI = math.pi / 2


@dataclass(frozen=True)
class Segment:
    """One primitive: ``kind`` in ``"L"``, ``"R"``, ``"S"``; signed arc ``length`` [m]."""

    kind: str
    length: float

    def advance(self, pose: Pose, s: float, rho: float) -> Pose:
        """The pose after driving ``s`` (signed, a part of ``length``) from ``pose``."""
        x, y, th = pose
        if self.kind == "S":
            return x + s * math.cos(th), y + s * math.sin(th), th
        sign = 1.0 if self.kind == "L" else -1.0
        th1 = th + sign * s / rho
        return (
            x + sign * rho * (math.sin(th1) - math.sin(th)),
            y - sign * rho * (math.cos(th1) - math.cos(th)),
            th1,
        )

    def curvature(self, rho: float) -> float:
        """Signed path curvature [1/m]: ``1/rho`` (L), ``-1/rho`` (R), 0 (S)."""
        return {"L": 1.0 / rho, "R": -1.0 / rho, "S": 0.0}[self.kind]


@dataclass(frozen=True)
class Path:
    """A planned path from ``start`` to ``goal`` with turning radius ``rho``."""

    start: Pose
    goal: Pose
    rho: float
    segments: tuple[Segment, ...]

    @property
    def length(self) -> float:
        """Total arc length [m] (reverse segments count positively)."""
        return sum(abs(s.length) for s in self.segments)

    @property
    def word(self) -> str:
        """Segment kinds with driving direction, e.g. ``"L+S+R+"`` or ``"L+R-L-"``."""
        return "".join(s.kind + ("-" if s.length < 0 else "+") for s in self.segments)

    def end_pose(self) -> Pose:
        """Where the path ends (heading not wrapped)."""
        pose = tuple(self.start)
        for seg in self.segments:
            pose = seg.advance(pose, seg.length, self.rho)
        return pose  # type: ignore[return-value]

    def trajectory(
        self, speed: float = 0.3, dt: float = 0.01, hold: float = 0.0
    ) -> ReferenceTrajectory:
        """The path driven at constant ``speed`` [m/s] (reversing where a segment is
        negative), sampled every ``dt``; ``hold`` seconds at the goal at rest follow.

        Returns
        -------
        ReferenceTrajectory
            Pose and velocities ``v_r = +-speed``, ``w_r = v_r kappa``.
        """
        if not (speed > 0 and dt > 0 and hold >= 0):
            raise ReferenceTrajectoryError(
                f"path trajectory: speed ({speed}) and dt ({dt}) must be > 0, hold >= 0"
            )
        segs = [s for s in self.segments if abs(s.length) > 0]
        bounds = np.concatenate([[0.0], np.cumsum([abs(s.length) / speed for s in segs])])
        total = bounds[-1] + hold
        t = np.arange(int(math.floor(total / dt + 1e-9)) + 1) * dt
        if t[-1] < total - 1e-12:
            t = np.append(t, total)
        starts = [tuple(self.start)]
        for seg in segs:
            starts.append(seg.advance(starts[-1], seg.length, self.rho))
        out = np.zeros((t.size, 5))
        for k, tk in enumerate(t):
            i = int(np.searchsorted(bounds, tk, side="right")) - 1
            if i >= len(segs):
                out[k] = (*starts[-1], 0.0, 0.0)
                continue
            seg = segs[i]
            v = math.copysign(speed, seg.length)
            pose = seg.advance(starts[i], v * (tk - bounds[i]), self.rho)
            out[k] = (*pose, v, v * seg.curvature(self.rho))
        return ReferenceTrajectory(t, *out.T)


# ------------------------------------------------------------------ helpers
def _mod2pi(a: float) -> float:
    """Angle in [0, 2 pi)."""
    r = math.fmod(a, 2 * math.pi)
    return r + 2 * math.pi if r < 0 else r


def _wrap(a: float) -> float:
    """Angle in (-pi, pi]."""
    r = _mod2pi(a + math.pi) - math.pi
    return math.pi if r == -math.pi else r


def _normalise(start: Pose, goal: Pose, rho: float) -> Pose:
    if not rho > 0:
        raise ReferenceTrajectoryError(f"turning radius must be > 0, got {rho}")
    dx, dy = goal[0] - start[0], goal[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    return (c * dx + s * dy) / rho, (-s * dx + c * dy) / rho, goal[2] - start[2]


def _path(start: Pose, goal: Pose, rho: float, kinds: str, lengths) -> Path:
    segs = tuple(Segment(k, float(n) * rho) for k, n in zip(kinds, lengths))
    return Path(tuple(start), tuple(goal), rho, segs)  # type: ignore[arg-type]


# ------------------------------------------------------------------ Dubins
def _circle(x: float, y: float, th: float, kind: str) -> tuple[float, float]:
    sign = 1.0 if kind == "L" else -1.0
    return x - sign * math.sin(th), y + sign * math.cos(th)


def _dubins_words(x: float, y: float, phi: float) -> Iterator[tuple[str, list[float]]]:
    """Unit-radius Dubins candidates from (0, 0, 0) to (x, y, phi)."""
    for w in ("LSL", "LSR", "RSL", "RSR"):
        c1, c2 = _circle(0, 0, 0, w[0]), _circle(x, y, phi, w[2])
        vx, vy = c2[0] - c1[0], c2[1] - c1[1]
        D = math.hypot(vx, vy)
        if w[0] == w[2]:
            gamma, straight = 0.0, D
        else:
            if D < 2:
                continue
            # the tangent keeps c1 on one side and c2 on the other at distance 1
            gamma = math.asin(2 / D) * (1 if w[0] == "L" else -1)
            straight = math.sqrt(max(D * D - 4, 0.0))
        psi = math.atan2(vy, vx) + gamma
        t = _mod2pi(psi) if w[0] == "L" else _mod2pi(-psi)
        q = _mod2pi(phi - psi) if w[2] == "L" else _mod2pi(psi - phi)
        yield w, [t, straight, q]
    for w in ("LRL", "RLR"):
        c1, c2 = _circle(0, 0, 0, w[0]), _circle(x, y, phi, w[2])
        vx, vy = c2[0] - c1[0], c2[1] - c1[1]
        D = math.hypot(vx, vy)
        if D > 4:
            continue
        base, half = math.atan2(vy, vx), math.acos(D / 4)
        s = 1.0 if w[0] == "L" else -1.0  # heading = position angle + s pi/2
        for side in (1.0, -1.0):
            a = base + side * half
            c3 = (c1[0] + 2 * math.cos(a), c1[1] + 2 * math.sin(a))
            h1 = a + s * _HALF_PI
            h2 = math.atan2(c3[1] - c2[1], c3[0] - c2[0]) + s * _HALF_PI
            t = _mod2pi(s * h1)
            p = _mod2pi(s * (h1 - h2))
            q = _mod2pi(s * (phi - h2))
            yield w, [t, p, q]


def dubins_candidates(start: Pose, goal: Pose, rho: float) -> list[Path]:
    """Every Dubins path (of the six words) from ``start`` to ``goal``."""
    x, y, phi = _normalise(start, goal, rho)
    return [_path(start, goal, rho, w, n) for w, n in _dubins_words(x, y, phi)]


def dubins_path(start: Pose, goal: Pose, rho: float) -> Path:
    """The shortest forward-only path from ``start`` to ``goal`` (poses ``(x, y, theta)``)."""
    return min(dubins_candidates(start, goal, rho), key=lambda p: p.length)


# ------------------------------------------------------------------ Reeds-Shepp
def _polar(x: float, y: float) -> tuple[float, float]:
    return math.hypot(x, y), math.atan2(y, x)


def _tau_omega(u: float, v: float, xi: float, eta: float, phi: float) -> tuple[float, float]:
    delta = _wrap(u - v)
    A = math.sin(u) - math.sin(delta)
    B = math.cos(u) - math.cos(delta) - 1
    t1 = math.atan2(eta * A - xi * B, xi * A + eta * B)
    t2 = 2 * (math.cos(delta) - math.cos(v) - math.cos(u)) + 3
    tau = _wrap(t1 + math.pi) if t2 < 0 else _wrap(t1)
    return tau, _wrap(tau - u + v - phi)


def _lsl(x, y, phi):  # 8.1  L+ S+ L+
    u, t = _polar(x - math.sin(phi), y - 1 + math.cos(phi))
    v = _wrap(phi - t)
    if t >= -_TOL and v >= -_TOL:
        return [t, u, v]


def _lsr(x, y, phi):  # 8.2  L+ S+ R+
    u1, t1 = _polar(x + math.sin(phi), y - 1 - math.cos(phi))
    if u1 * u1 >= 4:
        u = math.sqrt(u1 * u1 - 4)
        t = _wrap(t1 + math.atan2(2, u))
        v = _wrap(t - phi)
        if t >= -_TOL and v >= -_TOL:
            return [t, u, v]


def _lrl(x, y, phi):  # 8.3  L+ R- L
    u1, theta = _polar(x - math.sin(phi), y - 1 + math.cos(phi))
    if u1 <= 4:
        u = -2 * math.asin(u1 / 4)
        t = _wrap(theta + u / 2 + math.pi)
        v = _wrap(phi - t + u)
        if t >= -_TOL and u <= _TOL:
            return [t, u, v]


def _lrlr_u(x, y, phi):  # 8.7  L+ R+u L-u R-
    xi, eta = x + math.sin(phi), y - 1 - math.cos(phi)
    rho = (2 + math.hypot(xi, eta)) / 4
    if rho <= 1:
        u = math.acos(rho)
        t, v = _tau_omega(u, -u, xi, eta, phi)
        if t >= -_TOL and v <= _TOL:
            return [t, u, -u, v]


def _lrlr_uu(x, y, phi):  # 8.8  L+ R-u L-u R+
    xi, eta = x + math.sin(phi), y - 1 - math.cos(phi)
    rho = (20 - xi * xi - eta * eta) / 16
    if 0 <= rho <= 1:
        u = -math.acos(rho)
        if u >= -_HALF_PI:
            t, v = _tau_omega(u, u, xi, eta, phi)
            if t >= -_TOL and v >= -_TOL:
                return [t, u, u, v]


def _lrsl(x, y, phi):  # 8.9  L+ R-pi/2 S- L-
    rho, theta = _polar(x - math.sin(phi), y - 1 + math.cos(phi))
    if rho >= 2:
        r = math.sqrt(rho * rho - 4)
        u = 2 - r
        t = _wrap(theta + math.atan2(r, -2))
        v = _wrap(phi - _HALF_PI - t)
        if t >= -_TOL and u <= _TOL and v <= _TOL:
            return [t, -_HALF_PI, u, v]


def _lrsr(x, y, phi):  # 8.10  L+ R-pi/2 S- R-
    xi, eta = x + math.sin(phi), y - 1 - math.cos(phi)
    rho, theta = _polar(-eta, xi)
    if rho >= 2:
        t = theta
        u = 2 - rho
        v = _wrap(t + _HALF_PI - phi)
        if t >= -_TOL and u <= _TOL and v <= _TOL:
            return [t, -_HALF_PI, u, v]


def _lrslr(x, y, phi):  # 8.11  L+ R-pi/2 S- L-pi/2 R+
    xi, eta = x + math.sin(phi), y - 1 - math.cos(phi)
    rho, _ = _polar(xi, eta)
    if rho >= 2:
        u = 4 - math.sqrt(rho * rho - 4)
        if u <= _TOL:
            t = _wrap(math.atan2((4 - u) * xi - 2 * eta, -2 * xi + (u - 4) * eta))
            v = _wrap(t - phi)
            if t >= -_TOL and v >= -_TOL:
                return [t, -_HALF_PI, u, -_HALF_PI, v]


_SWAP = str.maketrans("LR", "RL")

#: (base formula, its kinds, whether the reversed reading is a distinct family)
_BASE: list[tuple[Callable, str, bool]] = [
    (_lsl, "LSL", False),
    (_lsr, "LSR", False),
    (_lrl, "LRL", True),
    (_lrlr_u, "LRLR", False),
    (_lrlr_uu, "LRLR", False),
    (_lrsl, "LRSL", True),
    (_lrsr, "LRSR", True),
    (_lrslr, "LRSLR", False),
]


def _rs_words(x: float, y: float, phi: float) -> Iterator[tuple[str, list[float]]]:
    """Unit-radius Reeds-Shepp candidates from (0, 0, 0) to (x, y, phi)."""
    xb = x * math.cos(phi) + y * math.sin(phi)
    yb = x * math.sin(phi) - y * math.cos(phi)
    for formula, kinds, reversible in _BASE:
        readings = [(x, y, False)] + ([(xb, yb, True)] if reversible else [])
        for px, py, backwards in readings:
            for flip in (False, True):
                for reflect in (False, True):
                    qx = -px if flip else px
                    qy = -py if reflect else py
                    qphi = -phi if flip != reflect else phi
                    sol = formula(qx, qy, qphi)
                    if sol is None:
                        continue
                    n = [-a for a in sol] if flip else list(sol)
                    k = kinds.translate(_SWAP) if reflect else kinds
                    if backwards:
                        n, k = n[::-1], k[::-1]
                    yield k, n


def reeds_shepp_candidates(start: Pose, goal: Pose, rho: float) -> list[Path]:
    """Every Reeds-Shepp path (of the 48 words) from ``start`` to ``goal``."""
    x, y, phi = _normalise(start, goal, rho)
    return [_path(start, goal, rho, k, n) for k, n in _rs_words(x, y, phi)]


def reeds_shepp_path(start: Pose, goal: Pose, rho: float) -> Path:
    """The shortest forward-and-reverse path from ``start`` to ``goal``."""
    return min(reeds_shepp_candidates(start, goal, rho), key=lambda p: p.length)
