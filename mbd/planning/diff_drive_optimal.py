"""Time-optimal paths of the bounded-velocity differential-drive robot (THEORY.md §11.3).

Model (Balkcom-Mason): ``q = (x, y, theta)``, wheel speeds ``u1`` (wheel 1, at
``(x - b sin theta, y + b cos theta)``) and ``u2`` (wheel 2, the other side) bounded by
``|u_i| <= 1``; ``q' = u1 f1 + u2 f2`` with ``f1 = (cos/2, sin/2, -1/(2b))`` and
``f2 = (cos/2, sin/2, 1/(2b))``.

Pontryagin's maximum principle gives the adjoint ``lambda = (c1, c2, c1 y - c2 x + c3)``
(constants ``c``), the Hamiltonian ``H = phi1 u1 + phi2 u2`` with the switching
functions ``phi_i = <lambda, f_i>``, and the optimal controls ``u_i = -sign(phi_i)``.
With the eta-line ``eta(x, y) = c1 y - c2 x + c3 = 0`` the switching functions are the
wheels' signed distances to it: ``phi1 = -eta(wheel 2) / (2b)``, ``phi2 = eta(wheel 1) /
(2b)``, so ``u1 = sign(eta(wheel 2))`` and ``u2 = -sign(eta(wheel 1))``: a wheel
reverses when the *other* wheel crosses the eta-line.  Generic controls are therefore
the four vertices of the control square: forward ``F`` (1, 1), backward ``B``
(-1, -1), spin left ``L`` (-1, 1) and spin right ``R`` (1, -1); singular arcs (a wheel
on the eta-line) are straight lines (both controls equal and constant).

:func:`time_optimal` searches the optimal motion among sequences of these primitives:
spin-translate-spin ``(L|R)(F|B)(L|R)`` and translate-spin-translate in closed form and
the five-segment spin-translate-spin-translate-spin family by a scan over its two free
angles refined by Nelder-Mead; three translations between fixed spins never need more
than two (an L1 problem on a line is minimal at a vertex).  :func:`extremal` integrates
the extremal of a given eta-line.  ``b`` is half the track width (wheel to centre).

:meth:`DDPath.reference` turns a path into a timed reference for the vehicle tracking
controllers, and :func:`polyline_path` a planner's polyline (spin, then drive, at each
waypoint) into a path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from mbd.system import ModelError

__all__ = [
    "PRIMITIVES",
    "DDPath",
    "eta",
    "extremal",
    "optimal_controls",
    "polyline_path",
    "switching_functions",
    "time_optimal",
    "wheel_positions",
]

#: Wheel speeds (u1, u2) of the four generic motion primitives.
PRIMITIVES = {"F": (1.0, 1.0), "B": (-1.0, -1.0), "L": (-1.0, 1.0), "R": (1.0, -1.0)}


def wheel_positions(q: np.ndarray, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Positions of wheel 1 and wheel 2 for the pose ``q``."""
    x, y, th = q
    return (
        np.array([x - b * np.sin(th), y + b * np.cos(th)]),
        np.array([x + b * np.sin(th), y - b * np.cos(th)]),
    )


def eta(p: np.ndarray, c: np.ndarray) -> float:
    """``eta(x, y) = c1 y - c2 x + c3``: zero on the eta-line."""
    return float(c[0] * p[1] - c[1] * p[0] + c[2])


def switching_functions(q: np.ndarray, c: np.ndarray, b: float) -> tuple[float, float]:
    """``phi_i = <lambda, f_i(q)>`` with ``lambda = (c1, c2, eta(x, y))``."""
    x, y, th = q
    lam = np.array([c[0], c[1], eta(np.array([x, y]), c)])
    f1 = np.array([np.cos(th) / 2, np.sin(th) / 2, -1 / (2 * b)])
    f2 = np.array([np.cos(th) / 2, np.sin(th) / 2, 1 / (2 * b)])
    return float(lam @ f1), float(lam @ f2)


def optimal_controls(q: np.ndarray, c: np.ndarray, b: float) -> tuple[float, float]:
    """``u1 = sign(eta(wheel 2))``, ``u2 = -sign(eta(wheel 1))`` (0 where singular)."""
    w1, w2 = wheel_positions(q, b)
    return float(np.sign(eta(w2, c))), float(-np.sign(eta(w1, c)))


def _advance(q: np.ndarray, u: tuple[float, float], t: float, b: float) -> np.ndarray:
    v, w = (u[0] + u[1]) / 2, (u[1] - u[0]) / (2 * b)
    x, y, th = q
    if abs(w) < 1e-15:
        return np.array([x + v * t * np.cos(th), y + v * t * np.sin(th), th])
    return np.array(
        [
            x + v / w * (np.sin(th + w * t) - np.sin(th)),
            y - v / w * (np.cos(th + w * t) - np.cos(th)),
            th + w * t,
        ]
    )


def extremal(q0: np.ndarray, c: np.ndarray, b: float, T: float, dt: float = 1e-3) -> np.ndarray:
    """Samples ``(N, 5)`` of ``(x, y, theta, u1, u2)`` along the extremal of the eta-line
    ``c`` from ``q0`` for ``T`` seconds (controls from :func:`optimal_controls` held over
    each step; a singular wheel keeps the other wheel's value, Theorem 6)."""
    q = np.asarray(q0, dtype=float)
    out = []
    for _ in range(int(np.ceil(T / dt))):
        u1, u2 = optimal_controls(q, c, b)
        if u1 == 0 and u2 == 0:
            break  # trivial extremal
        u1, u2 = (u2 if u1 == 0 else u1), (u1 if u2 == 0 else u2)
        out.append([*q, u1, u2])
        q = _advance(q, (u1, u2), dt, b)
    out.append([*q, np.nan, np.nan])
    return np.array(out)


@dataclass(frozen=True)
class DDPath:
    """A sequence of primitives ``(kind, duration)`` from ``start``; kinds of :data:`PRIMITIVES`."""

    start: tuple[float, float, float]
    segments: tuple[tuple[str, float], ...]
    b: float

    @property
    def time(self) -> float:
        return float(sum(t for _, t in self.segments))

    @property
    def word(self) -> str:
        return "".join(k for k, _ in self.segments)

    def end_pose(self) -> np.ndarray:
        q = np.asarray(self.start, dtype=float)
        for kind, t in self.segments:
            q = _advance(q, PRIMITIVES[kind], t, self.b)
        return q

    def reference(self, wheel_speed: float = 1.0, dt: float = 0.01, hold: float = 0.0):
        """The path driven with wheel rim speeds ``+-wheel_speed`` [m/s] as a timed
        reference ``(x_r, y_r, theta_r, v_r, w_r)`` for the tracking controllers
        (:class:`~mbd.models.vehicles.trajectories.ReferenceTrajectory`), at rest for
        ``hold`` seconds at the end."""
        from mbd.models.vehicles.trajectories import ReferenceTrajectory, ReferenceTrajectoryError

        if not (wheel_speed > 0 and dt > 0 and hold >= 0):
            raise ReferenceTrajectoryError(
                f"differential-drive path reference: wheel_speed ({wheel_speed}) and dt ({dt}) "
                f"must be > 0, hold ({hold}) >= 0"
            )
        bounds = np.concatenate([[0.0], np.cumsum([t for _, t in self.segments])]) / wheel_speed
        total = bounds[-1] + hold
        t = np.arange(int(np.floor(total / dt + 1e-9)) + 1) * dt
        starts = [np.asarray(self.start, dtype=float)]
        for kind, tk in self.segments:
            starts.append(_advance(starts[-1], PRIMITIVES[kind], tk, self.b))
        out = np.zeros((t.size, 5))
        for k, tk in enumerate(t):
            i = int(np.searchsorted(bounds, tk, side="right")) - 1
            if i >= len(self.segments):
                out[k] = (*starts[-1], 0.0, 0.0)
                continue
            u = np.asarray(PRIMITIVES[self.segments[i][0]]) * wheel_speed
            q = _advance(starts[i], tuple(u), tk - bounds[i], self.b)
            out[k] = (*q, (u[0] + u[1]) / 2, (u[1] - u[0]) / (2 * self.b))
        return ReferenceTrajectory(t, *out.T)

    def sample(self, dt: float = 0.01) -> np.ndarray:
        """``(N, 5)`` samples of ``(x, y, theta, u1, u2)`` along the path."""
        q = np.asarray(self.start, dtype=float)
        out = []
        for kind, t in self.segments:
            u = PRIMITIVES[kind]
            for s in np.arange(0.0, t, dt):
                out.append([*_advance(q, u, s, self.b), *u])
            q = _advance(q, u, t, self.b)
        out.append([*q, np.nan, np.nan])
        return np.array(out)


def polyline_path(
    points: np.ndarray, theta0: float, b: float, theta_end: float | None = None
) -> DDPath:
    """Spin toward each next waypoint, drive straight to it (a grid, RRT or PRM path as
    a differential-drive motion); a final spin to ``theta_end`` if given."""
    P = np.asarray(points, dtype=float)
    steps, th = [], float(theta0)
    for a, c in zip(P, P[1:]):
        d = c - a
        if np.hypot(*d) < 1e-12:
            continue
        head = float(np.arctan2(d[1], d[0]))
        steps += [("spin", _wrap(head - th)), ("move", float(np.hypot(*d)))]
        th = head
    if theta_end is not None:
        steps.append(("spin", _wrap(theta_end - th)))
    return _to_path(np.array([*P[0], theta0]), steps, b)


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def _rtrtr(q0: np.ndarray, q1: np.ndarray, b: float, a1: float, a2: float):
    """Spin a1, translate d1, spin a2, translate d2, spin a3 (translations solved)."""
    d = q1[:2] - q0[:2]
    t1, t2 = q0[2] + a1, q0[2] + a1 + a2
    A = np.array([[np.cos(t1), np.cos(t2)], [np.sin(t1), np.sin(t2)]])
    if abs(np.linalg.det(A)) < 1e-9:
        return None
    d1, d2 = np.linalg.solve(A, d)
    a3 = _wrap(q1[2] - t2)
    return [("spin", a1), ("move", d1), ("spin", a2), ("move", d2), ("spin", a3)]


def _cost(steps, b: float) -> float:
    return sum(abs(v) * (b if k == "spin" else 1.0) for k, v in steps)


def _to_path(q0: np.ndarray, steps, b: float) -> DDPath:
    segs = []
    for k, v in steps:
        if abs(v) < 1e-12:
            continue
        kind = ("L" if v > 0 else "R") if k == "spin" else ("F" if v > 0 else "B")
        t = abs(v) * (b if k == "spin" else 1.0)
        if segs and segs[-1][0] == kind:
            segs[-1] = (kind, segs[-1][1] + t)
        else:
            segs.append((kind, t))
    return DDPath(tuple(float(v) for v in q0), tuple(segs), b)


def time_optimal(
    start: tuple[float, float, float],
    goal: tuple[float, float, float],
    b: float = 0.25,
    n_scan: int = 48,
) -> DDPath:
    """The fastest primitive sequence from ``start`` to ``goal`` (wheel speed bound 1).

    Spinning by ``a`` takes ``b |a|``, translating by ``d`` takes ``|d|``.  Candidates:
    spin-translate-spin with forward or backward translation, translate-spin-translate,
    and spin-translate-spin-translate-spin (scan of ``n_scan`` x ``n_scan`` angle pairs,
    the best refined with Nelder-Mead).
    """
    q0, q1 = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    if not b > 0 or q0.shape != (3,) or q1.shape != (3,):
        raise ModelError(
            f"time_optimal: start and goal must be poses (x, y, theta) and the half track "
            f"b > 0, got start {q0.tolist()}, goal {q1.tolist()}, b = {b}"
        )
    d = q1[:2] - q0[:2]
    dist = float(np.hypot(*d))
    cands = []
    if dist < 1e-12:
        cands.append([("spin", _wrap(q1[2] - q0[2]))])
    else:
        head = float(np.arctan2(d[1], d[0]))
        for sgn, h in ((1.0, head), (-1.0, head + np.pi)):
            a1 = _wrap(h - q0[2])
            cands.append([("spin", a1), ("move", sgn * dist), ("spin", _wrap(q1[2] - q0[2] - a1))])
    dth = _wrap(q1[2] - q0[2])
    for a in (dth, dth - 2 * np.pi * np.sign(dth)):  # translate-spin-translate
        A = np.array([[np.cos(q0[2]), np.cos(q0[2] + a)], [np.sin(q0[2]), np.sin(q0[2] + a)]])
        if abs(np.linalg.det(A)) > 1e-9:
            d1, d2 = np.linalg.solve(A, d)
            cands.append([("move", d1), ("spin", a), ("move", d2)])
    grid = np.linspace(-np.pi, np.pi, n_scan, endpoint=False)
    best, best_x = np.inf, None
    for a1 in grid:
        for a2 in grid:
            s = _rtrtr(q0, q1, b, a1, a2)
            if s is not None and _cost(s, b) < best:
                best, best_x = _cost(s, b), (a1, a2)
    if best_x is not None:

        def f(x: np.ndarray) -> float:
            s = _rtrtr(q0, q1, b, x[0], x[1])
            return _cost(s, b) if s is not None else 1e9

        res = minimize(
            f, np.array(best_x), method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12}
        )
        s = _rtrtr(q0, q1, b, *res.x)
        if s is not None:
            cands.append(s)
    steps = min(cands, key=lambda s: _cost(s, b))
    return _to_path(q0, steps, b)
