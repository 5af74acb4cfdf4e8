"""Graph search: forward (BFS, DFS, Dijkstra, A*, best-first, iterative deepening),
backward and bidirectional (docs/THEORY.md §14; LaValle, Planning Algorithms, 2006, §2.2).

The general forward search keeps a queue ``Q`` of alive nodes: take the first node
``x``, stop if it is the goal, otherwise for every action ``u`` add ``x' = f(x, u)`` to
``Q`` if it was not reached before (or, for the cost-ordered methods, if it is reached
more cheaply).  The methods differ only in the order of ``Q``:

* breadth-first: FIFO; depth-first: LIFO;
* Dijkstra: cost-to-come ``C(x)``; A*: ``C(x) + G(x)`` with an estimate ``G`` of the
  cost-to-go (optimal if ``G`` never overestimates); best-first: ``G(x)`` alone (greedy,
  not optimal);
* iterative deepening: depth-first search limited to depth 1, 2, ... until the goal is
  found (the first depth that works is the fewest-edges depth).

Backward search runs the forward search from the goal over the predecessors; the
bidirectional search grows a Dijkstra tree from each end, alternately, and stops when the
two frontiers meet and no cheaper meeting point can appear.  A graph is any object with
``neighbors(x)`` (and ``predecessors(x)`` for backward/bidirectional) yielding
``(x', cost)`` pairs.
"""

from __future__ import annotations

import heapq
import itertools
from collections import deque
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

from mbd.errors import MbdError
from mbd.system import ModelError

__all__ = [
    "METHODS",
    "Graph",
    "NoPath",
    "SearchResult",
    "backward_search",
    "bidirectional_search",
    "forward_search",
    "iterative_deepening",
]

METHODS = ("bfs", "dfs", "dijkstra", "astar", "best_first")


class NoPath(MbdError):
    """The goal cannot be reached from the start."""


class Graph(Protocol):
    """What the searches need from a graph."""

    def neighbors(self, x: Any) -> Iterable[tuple[Any, float]]: ...


@dataclass
class SearchResult:
    """A found path with its cost and what the search did to find it.

    ``expanded`` lists nodes in the order they were taken off the queue (for plots and
    for comparing methods), ``parent`` is the search tree, ``meet`` the node where a
    bidirectional search joined its two trees.
    """

    path: list
    cost: float
    expanded: list = field(default_factory=list)
    parent: dict = field(default_factory=dict)
    meet: Hashable | None = None

    @property
    def n_expanded(self) -> int:
        return len(self.expanded)


def _edges(graph: Any, backward: bool) -> Callable[[Any], Iterable[tuple[Any, float]]]:
    if not backward:
        return graph.neighbors
    if not hasattr(graph, "predecessors"):
        raise ModelError("backward search needs a graph with predecessors(x)")
    return graph.predecessors


def _trace(parent: dict, x: Any) -> list:
    path = [x]
    while parent[path[-1]] is not None:
        path.append(parent[path[-1]])
    return path[::-1]


def _path_cost(graph: Any, path: list) -> float:
    total = 0.0
    for a, b in zip(path, path[1:]):
        total += min(c for n, c in graph.neighbors(a) if n == b)
    return total


def forward_search(
    graph: Any,
    start: Hashable,
    goal: Hashable,
    method: str = "astar",
    heuristic: Callable[[Any], float] | None = None,
    *,
    _backward: bool = False,
) -> SearchResult:
    """Search from ``start`` to ``goal`` with one of :data:`METHODS`.

    Parameters
    ----------
    graph:
        Object with ``neighbors(x)`` yielding ``(x', cost)``.
    method:
        ``"bfs"``, ``"dfs"``, ``"dijkstra"``, ``"astar"`` or ``"best_first"``.
    heuristic:
        Cost-to-go estimate ``G(x)`` (needed by ``astar`` and ``best_first``).

    Raises
    ------
    NoPath
        When the queue runs empty before the goal is reached.
    """
    if method not in METHODS:
        raise ModelError(f"unknown search method {method!r}; choose one of {', '.join(METHODS)}")
    if method in ("astar", "best_first") and heuristic is None:
        raise ModelError(f"search method {method!r} needs a heuristic G(x)")
    edges = _edges(graph, _backward)
    parent: dict = {start: None}
    expanded: list = []
    if method in ("bfs", "dfs"):
        queue: deque = deque([start])
        pop = queue.popleft if method == "bfs" else queue.pop
        done: set = set()
        while queue:
            x = pop()
            if x in done:
                continue
            done.add(x)
            expanded.append(x)
            if x == goal:
                path = _trace(parent, x)
                cost = _path_cost(graph, path[::-1] if _backward else path)
                return SearchResult(path, cost, expanded, parent)
            for y, _ in edges(x):
                if y not in parent or (method == "dfs" and y not in done):
                    parent[y] = x
                    queue.append(y)
        raise NoPath(f"{method}: no path from {start} to {goal}")
    h = heuristic or (lambda x: 0.0)
    g = {start: 0.0}
    tie = itertools.count()

    key: Callable[[Any], float] = {
        "dijkstra": lambda x: g[x],
        "astar": lambda x: g[x] + h(x),
        "best_first": h,
    }[method]

    heap = [(key(start), next(tie), start)]
    closed: set = set()
    while heap:
        _, _, x = heapq.heappop(heap)
        if x in closed:
            continue
        closed.add(x)
        expanded.append(x)
        if x == goal:
            return SearchResult(_trace(parent, x), g[x], expanded, parent)
        for y, c in edges(x):
            if y in closed:
                continue
            gy = g[x] + c
            if y not in g or gy < g[y]:
                g[y] = gy
                parent[y] = x
                heapq.heappush(heap, (key(y), next(tie), y))
    raise NoPath(f"{method}: no path from {start} to {goal}")


def backward_search(
    graph: Any,
    start: Hashable,
    goal: Hashable,
    method: str = "dijkstra",
    heuristic: Callable[[Any], float] | None = None,
) -> SearchResult:
    """Forward search from ``goal`` over ``graph.predecessors``; the path runs start to goal.

    ``heuristic`` estimates the cost from ``start`` to a node (the backward cost-to-go).
    """
    res = forward_search(graph, goal, start, method, heuristic, _backward=True)
    res.path = res.path[::-1]
    return res


def iterative_deepening(
    graph: Any, start: Hashable, goal: Hashable, max_depth: int = 10_000
) -> SearchResult:
    """Depth-limited depth-first search for depth limits 0, 1, 2, ...

    The first limit that reaches the goal is the fewest number of edges; ``expanded``
    counts the expansions of all rounds.
    """
    expanded: list = []
    for limit in range(max_depth + 1):
        best_depth: dict = {start: 0}
        stack = [(start, [start])]
        more = False
        while stack:
            x, path = stack.pop()
            expanded.append(x)
            if x == goal:
                parent = {a: b for a, b in zip(path[1:], path)} | {start: None}
                return SearchResult(path, _path_cost(graph, path), expanded, parent)
            if len(path) - 1 == limit:
                more = True
                continue
            for y, _ in graph.neighbors(x):
                d = len(path)
                if best_depth.get(y, d + 1) > d:
                    best_depth[y] = d
                    stack.append((y, path + [y]))
        if not more:
            break
    raise NoPath(f"iterative deepening: no path from {start} to {goal} within depth {max_depth}")


def bidirectional_search(graph: Any, start: Hashable, goal: Hashable) -> SearchResult:
    """Dijkstra trees from ``start`` (over neighbours) and ``goal`` (over predecessors).

    The trees grow alternately; every edge that reaches a node settled or seen by the
    other tree is a candidate meeting ``mu = g_f(x) + c + g_b(y)``.  The search stops
    when the two smallest queue keys sum to at least the best ``mu`` (no cheaper path can
    remain), which makes the result optimal.
    """
    back = _edges(graph, True)
    g = ({start: 0.0}, {goal: 0.0})
    parent: tuple[dict, dict] = ({start: None}, {goal: None})
    heaps: tuple[list, list] = ([(0.0, 0, start)], [(0.0, 0, goal)])
    closed: tuple[set, set] = (set(), set())
    tie = itertools.count(1)
    expanded: list = []
    best, meet = (0.0, start) if start == goal else (float("inf"), None)
    side = 0
    while heaps[0] and heaps[1]:
        if heaps[0][0][0] + heaps[1][0][0] >= best:
            break
        _, _, x = heapq.heappop(heaps[side])
        if x not in closed[side]:
            closed[side].add(x)
            expanded.append(x)
            for y, c in (graph.neighbors if side == 0 else back)(x):
                gy = g[side][x] + c
                if y not in g[side] or gy < g[side][y]:
                    g[side][y] = gy
                    parent[side][y] = x
                    heapq.heappush(heaps[side], (gy, next(tie), y))
                if y in g[1 - side] and gy + g[1 - side][y] < best:
                    best, meet = gy + g[1 - side][y], y
        side = 1 - side
    if meet is None:
        raise NoPath(f"bidirectional: no path from {start} to {goal}")
    path = _trace(parent[0], meet) + _trace(parent[1], meet)[::-1][1:]
    merged = dict(parent[0])
    for a, b in zip(path, path[1:]):
        merged[b] = a
    return SearchResult(path, best, expanded, merged, meet)
