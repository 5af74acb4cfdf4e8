"""What the sampling-based planners return, and their shared sampling helpers.

Theory and sources: docs/THEORY.md §15.

A :class:`Plan` is a collision-free polyline from start to goal in configuration space
together with the graph the planner built (tree or roadmap) for plots and statistics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mbd.errors import MbdError

__all__ = ["Plan", "PlanningFailed", "check_endpoints", "path_length", "shortcut", "steer"]


class PlanningFailed(MbdError):
    """A planner that did not find a path within its budget."""


@dataclass
class Plan:
    """A path ``(m, d)`` from start to goal and the planner's graph.

    ``nodes`` (k, d) and ``edges`` (index pairs) describe the tree or roadmap,
    ``iterations`` how many samples the planner drew.
    """

    path: np.ndarray
    nodes: np.ndarray
    edges: list[tuple[int, int]]
    iterations: int
    planner: str
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def length(self) -> float:
        return path_length(self.path)


def path_length(path: np.ndarray) -> float:
    """Sum of the Euclidean lengths of the segments of a polyline."""
    return float(np.sum(np.linalg.norm(np.diff(np.asarray(path, float), axis=0), axis=1)))


def check_endpoints(space: Any, start: Any, goal: Any) -> tuple[np.ndarray, np.ndarray]:
    """``start`` and ``goal`` as arrays, or :class:`PlanningFailed` naming the one in collision."""
    out = []
    for what, q in (("start", start), ("goal", goal)):
        q = np.asarray(q, dtype=float)
        if q.shape != space.lower.shape:
            raise PlanningFailed(
                f"{what} {q.tolist()} has dimension {q.size}, the space {space.lower.size}"
            )
        if not space.is_free(q):
            raise PlanningFailed(f"{what} configuration {q.tolist()} is in collision")
        out.append(q)
    return out[0], out[1]


def steer(space: Any, a: np.ndarray, b: np.ndarray, resolution: float) -> np.ndarray | None:
    """The furthest configuration from ``a`` toward ``b`` reachable in a straight line.

    The segment is walked in pieces of at most ``resolution``; the end of the last
    collision-free piece is returned (the stopping configuration), ``None`` if not even
    the first piece is free; the whole segment is tried first.
    """
    if space.segment_free(a, b):
        return b
    d = float(np.linalg.norm(b - a))
    n = max(1, int(np.ceil(d / resolution)))
    last = None
    prev = a
    for k in range(1, n + 1):
        q = a + (b - a) * k / n
        if not space.segment_free(prev, q):
            break
        last = prev = q
    return last


def shortcut(space: Any, path: np.ndarray) -> np.ndarray:
    """Greedy shortcutting: from each vertex jump to the furthest later vertex it sees.

    The result visits a subsequence of ``path`` (so it is never longer) and every new
    segment is checked with ``space.segment_free``.
    """
    P = np.asarray(path, dtype=float)
    out, i = [P[0]], 0
    while i < len(P) - 1:
        j = len(P) - 1
        while j > i + 1 and not space.segment_free(P[i], P[j]):
            j -= 1
        out.append(P[j])
        i = j
    return np.asarray(out)
