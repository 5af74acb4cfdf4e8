"""Collision checking: 2-D polygonal worlds, planar arms and the SCARA in joint space.

Theory and sources: docs/THEORY.md §15.1.

A :class:`World` is a rectangle with polygonal obstacles.  A configuration space (the
plane itself for a point robot, or the joint space of an arm) is anything with
``lower``, ``upper`` (box bounds), ``is_free(q)`` and ``segment_free(a, b)``:

* :class:`PointSpace` - a point (or disc of radius ``radius``) robot in a world;
  segments are checked exactly (segment/edge intersection and clearance);
* :class:`PlanarArmSpace` - a planar serial arm with revolute joints whose links are
  line segments; a configuration collides when a link crosses an obstacle;
* :class:`ScaraSpace` - the SCARA (:func:`mbd.models.robots.scara`) among prismatic
  obstacles (polygon footprint, height): links in their horizontal plane, the quill
  down to the tool tip.

Arm segments are checked at configurations no further apart than ``step`` (rad).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from mbd.errors import MbdError

__all__ = [
    "CollisionError",
    "PlanarArmSpace",
    "PointSpace",
    "Polygon",
    "ScaraSpace",
    "World",
    "point_in_polygon",
    "segment_polygon_distance",
    "segments_intersect",
]


class CollisionError(MbdError, ValueError):
    """A world, robot or configuration that the checker cannot use."""


@dataclass(frozen=True)
class Polygon:
    """A simple polygon given by its vertices (either orientation), with a ``height``
    for worlds where height matters (the SCARA); ``name`` appears in messages."""

    vertices: np.ndarray
    name: str = "obstacle"
    height: float = np.inf

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise CollisionError(f"polygon '{self.name}': needs >= 3 (x, y) vertices")
        object.__setattr__(self, "vertices", v)

    @classmethod
    def box(
        cls, x0: float, y0: float, x1: float, y1: float, name: str = "box", height: float = np.inf
    ) -> Polygon:
        """Axis-aligned rectangle with corners ``(x0, y0)`` and ``(x1, y1)``."""
        return cls(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]), name, height)

    @property
    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices, np.roll(self.vertices, -1, axis=0)


def point_in_polygon(p: np.ndarray, poly: Polygon) -> bool:
    """Even-odd ray casting (points on the boundary count as inside)."""
    a, b = poly.edges
    x, y = float(p[0]), float(p[1])
    if segment_polygon_distance(np.array([x, y]), np.array([x, y]), poly) <= 1e-12:
        return True
    cross = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xs = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return bool(np.count_nonzero(cross & (xs > x)) % 2)


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
        c[..., 0] - a[..., 0]
    )


def segments_intersect(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether segment ``pq`` meets each segment ``a[k] b[k]`` (touching counts)."""
    return _segment_distance(p, q, a, b) <= 1e-12


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    L2 = np.einsum("...i,...i->...", ab, ab)
    t = np.clip(np.einsum("...i,...i->...", p - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def _segment_distance(p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d1, d2 = _orient(p, q, a), _orient(p, q, b)
    d3, d4 = _orient(a, b, p), _orient(a, b, q)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    d = np.minimum.reduce(
        [
            _point_segment(p, a, b),
            _point_segment(q, a, b),
            _point_segment(a, p, q),
            _point_segment(b, p, q),
        ]
    )
    return np.where(crossing, 0.0, d)


def segment_polygon_distance(p: np.ndarray, q: np.ndarray, poly: Polygon) -> float:
    """Distance between segment ``pq`` and the boundary of ``poly``."""
    a, b = poly.edges
    return float(np.min(_segment_distance(np.asarray(p, float), np.asarray(q, float), a, b)))


@dataclass(frozen=True)
class World:
    """A rectangle ``lower``..``upper`` with polygonal obstacles."""

    lower: tuple[float, float]
    upper: tuple[float, float]
    obstacles: tuple[Polygon, ...] = ()
    name: str = "world"

    @cached_property
    def _edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self.obstacles:
            return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, dtype=int)
        a = np.vstack([poly.edges[0] for poly in self.obstacles])
        b = np.vstack([poly.edges[1] for poly in self.obstacles])
        starts = np.cumsum([0] + [len(poly.vertices) for poly in self.obstacles[:-1]])
        return a, b, starts

    def inside(self, p: np.ndarray) -> bool:
        """True when point ``p`` lies in (or on) some obstacle."""
        a, b, starts = self._edges
        if not len(a):
            return False
        x, y = float(p[0]), float(p[1])
        cross = (a[:, 1] > y) != (b[:, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xs = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        hits = np.add.reduceat((cross & (xs > x)).astype(int), starts)
        return bool(np.any(hits % 2)) or bool(
            np.min(_point_segment(np.asarray(p, float), a, b)) <= 1e-12
        )

    def clearance(self, p: np.ndarray) -> float:
        """Distance from point ``p`` to the nearest obstacle or wall, 0 inside one."""
        walls = min(min(p[k] - self.lower[k], self.upper[k] - p[k]) for k in range(2))
        a, b, _ = self._edges
        if not len(a):
            return max(0.0, float(walls))
        if self.inside(p):
            return 0.0
        return max(0.0, min(float(walls), float(np.min(_point_segment(p, a, b)))))

    def segment_clear(self, p: np.ndarray, q: np.ndarray, radius: float = 0.0) -> bool:
        """True when segment ``pq`` stays inside the rectangle, out of every obstacle and
        more than ``radius`` away from them."""
        for x in (p, q):
            for k in range(2):
                if not self.lower[k] + radius <= x[k] <= self.upper[k] - radius:
                    return False
        a, b, _ = self._edges
        if not len(a):
            return True
        if np.min(_segment_distance(np.asarray(p, float), np.asarray(q, float), a, b)) <= max(
            radius, 1e-12
        ):
            return False
        return not self.inside(p)


@dataclass(frozen=True)
class PointSpace:
    """Configuration space of a point (disc of ``radius``) robot in ``world``."""

    world: World
    radius: float = 0.0

    @property
    def lower(self) -> np.ndarray:
        return np.asarray(self.world.lower, dtype=float)

    @property
    def upper(self) -> np.ndarray:
        return np.asarray(self.world.upper, dtype=float)

    def is_free(self, q: np.ndarray) -> bool:
        q = np.asarray(q, dtype=float)
        return self.world.segment_clear(q, q, self.radius)

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        return self.world.segment_clear(np.asarray(a, float), np.asarray(b, float), self.radius)

    def clearance(self, q: np.ndarray) -> float:
        """Distance from the robot's boundary to the nearest obstacle or wall (0 in collision)."""
        return max(0.0, self.world.clearance(np.asarray(q, float)) - self.radius)


def _segment_free_by_steps(space, a: np.ndarray, b: np.ndarray, step: float) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
    return all(space.is_free(a + (b - a) * k / n) for k in range(n + 1))


@dataclass(frozen=True)
class PlanarArmSpace:
    """Joint space of a planar revolute arm with ``lengths`` [m] and joint ``limits``.

    Link ``i`` is the segment between joints ``i`` and ``i + 1``; joint angles are
    relative (``theta_i`` measured from link ``i - 1``), the base sits at ``base``.
    """

    world: World
    lengths: tuple[float, ...]
    limits: np.ndarray = field(default_factory=lambda: np.array([[-np.pi, np.pi]] * 2))
    base: tuple[float, float] = (0.0, 0.0)
    step: float = 0.01

    def __post_init__(self) -> None:
        lim = np.asarray(self.limits, dtype=float)
        if lim.shape != (len(self.lengths), 2):
            raise CollisionError(
                f"planar arm: limits must have shape ({len(self.lengths)}, 2), got {lim.shape}"
            )
        object.__setattr__(self, "limits", lim)

    @property
    def lower(self) -> np.ndarray:
        return self.limits[:, 0]

    @property
    def upper(self) -> np.ndarray:
        return self.limits[:, 1]

    def joints(self, q: Sequence[float]) -> np.ndarray:
        """Positions of the base, the joints and the tip, shape (n + 1, 2)."""
        ang = np.cumsum(np.asarray(q, dtype=float))
        steps = np.stack([np.cos(ang), np.sin(ang)], axis=1) * np.asarray(self.lengths)[:, None]
        return np.vstack([self.base, self.base + np.cumsum(steps, axis=0)])

    def is_free(self, q: np.ndarray) -> bool:
        q = np.asarray(q, dtype=float)
        if np.any(q < self.lower) or np.any(q > self.upper):
            return False
        P = self.joints(q)
        return all(self.world.segment_clear(P[i], P[i + 1]) for i in range(len(self.lengths)))

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        return _segment_free_by_steps(self, a, b, self.step)


@dataclass(frozen=True)
class ScaraSpace:
    """Joint space ``(q1, q2)`` of the SCARA at quill extension ``q3`` among prisms.

    The links (inner ``a1``, outer ``a2``) move in the plane at height ``d1``: they hit
    obstacles taller than ``d1``.  The quill hangs from the end of the outer link down to
    the tool tip at height ``d1 + q3`` (``q3 <= 0``): it hits obstacles taller than the tip whose
    footprint contains the tip; the links stay inside the world rectangle.  Geometry and
    joint limits are those of ``arm`` (default :func:`mbd.models.robots.scara`).
    """

    world: World
    q3: float = 0.0
    arm: object = None
    step: float = 0.01

    def __post_init__(self) -> None:
        if self.arm is None:
            from mbd.models.robots import scara

            object.__setattr__(self, "arm", scara(armature=False, friction=False))
        links = self.arm.links  # type: ignore[attr-defined]
        object.__setattr__(self, "_a", (float(links[0].a), float(links[1].a)))
        object.__setattr__(self, "_d1", float(links[0].d))
        object.__setattr__(self, "_z_tip", float(self.tool_tip(np.zeros(2))[2]))
        w = self.world
        tall = tuple(p for p in w.obstacles if p.height > self._d1)  # type: ignore[attr-defined]
        under = tuple(p for p in w.obstacles if p.height > self._z_tip)  # type: ignore[attr-defined]
        object.__setattr__(self, "_links_world", World(w.lower, w.upper, tall, w.name))
        object.__setattr__(self, "_quill_world", World(w.lower, w.upper, under, w.name))

    @property
    def lower(self) -> np.ndarray:
        return np.asarray(self.arm.qlim, dtype=float)[:2, 0]  # type: ignore[attr-defined]

    @property
    def upper(self) -> np.ndarray:
        return np.asarray(self.arm.qlim, dtype=float)[:2, 1]  # type: ignore[attr-defined]

    def tool_tip(self, q: Sequence[float]) -> np.ndarray:
        """Tool tip ``(x, y, z)`` from the arm's own forward kinematics."""
        full = np.zeros(self.arm.n)  # type: ignore[attr-defined]
        full[:2] = q[:2]
        full[2] = self.q3
        return self.arm.forward_kinematics(full)[:3, 3]  # type: ignore[attr-defined]

    def is_free(self, q: np.ndarray) -> bool:
        q = np.asarray(q, dtype=float)
        if np.any(q < self.lower) or np.any(q > self.upper):
            return False
        a1, a2 = self._a  # type: ignore[attr-defined]
        elbow = a1 * np.array([np.cos(q[0]), np.sin(q[0])])
        tip = elbow + a2 * np.array([np.cos(q[0] + q[1]), np.sin(q[0] + q[1])])
        links = self._links_world  # type: ignore[attr-defined]
        for p, r in ((np.zeros(2), elbow), (elbow, tip)):
            if links.obstacles and not links.segment_clear(p, r):
                return False
        return not self._quill_world.inside(tip)  # type: ignore[attr-defined]

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> bool:
        return _segment_free_by_steps(self, a, b, self.step)
