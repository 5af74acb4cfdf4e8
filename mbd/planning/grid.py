"""Discretised configuration spaces: occupancy grids as graphs for the searches.

Theory and sources: docs/THEORY.md §14.

A :class:`Grid` is a 2-D array of free/blocked cells over a rectangle of the
configuration space (the plane of a mobile robot, or two joint angles of an arm); its
cells are the nodes of a graph whose edges join neighbouring free cells (4- or
8-connected, edge cost the Euclidean distance between cell centres).
:func:`grid_from_checker` samples any collision checker at the cell centres.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from mbd.errors import MbdError

__all__ = ["Cell", "Grid", "GridError", "grid_from_checker", "grid_from_text"]

Cell = tuple[int, int]

_STEPS4 = ((1, 0), (-1, 0), (0, 1), (0, -1))
_STEPS8 = _STEPS4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))


class GridError(MbdError, ValueError):
    """A grid or a cell on it that cannot be used as given."""


@dataclass(frozen=True)
class Grid:
    """Occupancy grid: ``blocked[i, j]`` is True where cell ``(i, j)`` is in collision.

    Parameters
    ----------
    blocked:
        Boolean array (rows along the first coordinate, columns along the second).
    lower, cell:
        Coordinates of the corner of cell ``(0, 0)`` and the cell size per axis.
    connectivity:
        4 (axis moves) or 8 (diagonal moves too, cost ``sqrt(2)`` cells).
    """

    blocked: np.ndarray
    lower: tuple[float, float] = (0.0, 0.0)
    cell: tuple[float, float] = (1.0, 1.0)
    connectivity: int = 4

    def __post_init__(self) -> None:
        if self.blocked.ndim != 2:
            raise GridError(f"grid: blocked must be 2-D, got shape {self.blocked.shape}")
        if self.connectivity not in (4, 8):
            raise GridError(f"grid: connectivity must be 4 or 8, got {self.connectivity}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape  # type: ignore[return-value]

    def is_free(self, c: Cell) -> bool:
        """True when ``c`` lies on the grid and is not blocked."""
        i, j = c
        n, m = self.shape
        return 0 <= i < n and 0 <= j < m and not self.blocked[i, j]

    def check(self, c: Cell, what: str) -> Cell:
        """``c`` as a tuple of ints, or :class:`GridError` naming ``what`` if not free."""
        c = (int(c[0]), int(c[1]))
        if not self.is_free(c):
            raise GridError(f"{what} cell {c} is blocked or off the {self.shape} grid")
        return c

    def neighbors(self, c: Cell) -> Iterator[tuple[Cell, float]]:
        """Free neighbours of ``c`` with the edge cost (distance between centres)."""
        steps = _STEPS4 if self.connectivity == 4 else _STEPS8
        hx, hy = self.cell
        for di, dj in steps:
            d = (c[0] + di, c[1] + dj)
            if not self.is_free(d):
                continue
            if (
                di
                and dj
                and not (self.is_free((c[0] + di, c[1])) and self.is_free((c[0], c[1] + dj)))
            ):
                continue  # no corner cutting past a blocked cell
            yield d, math.hypot(di * hx, dj * hy)

    predecessors = neighbors  # the grid graph is undirected

    def center(self, c: Cell) -> np.ndarray:
        """Coordinates of the centre of cell ``c``."""
        return np.array([self.lower[k] + (c[k] + 0.5) * self.cell[k] for k in range(2)])

    def cell_of(self, x: np.ndarray) -> Cell:
        """The cell containing point ``x``."""
        return tuple(int(np.floor((x[k] - self.lower[k]) / self.cell[k])) for k in range(2))  # type: ignore[return-value]

    def euclidean(self, goal: Cell) -> Callable[[Cell], float]:
        """Admissible heuristic: straight-line distance between cell centres to ``goal``."""
        hx, hy = self.cell
        return lambda c: math.hypot((c[0] - goal[0]) * hx, (c[1] - goal[1]) * hy)

    def manhattan(self, goal: Cell) -> Callable[[Cell], float]:
        """Heuristic ``|di| hx + |dj| hy`` (admissible for 4-connected grids only)."""
        hx, hy = self.cell
        return lambda c: abs(c[0] - goal[0]) * hx + abs(c[1] - goal[1]) * hy


def grid_from_text(text: str, connectivity: int = 4) -> Grid:
    """A grid drawn as text: ``#`` blocked, anything else free; first line is row 0."""
    rows = [line for line in text.strip("\n").splitlines()]
    width = max(len(r) for r in rows)
    blocked = np.array([[ch == "#" for ch in r.ljust(width)] for r in rows], dtype=bool)
    return Grid(blocked, connectivity=connectivity)


def grid_from_checker(
    is_free: Callable[[np.ndarray], bool],
    lower: tuple[float, float],
    upper: tuple[float, float],
    shape: tuple[int, int],
    connectivity: int = 8,
) -> Grid:
    """Discretise a configuration space: a cell is blocked when its centre collides.

    Parameters
    ----------
    is_free:
        Collision checker of one configuration (2-vector).
    lower, upper:
        The rectangle of configurations covered.
    shape:
        Number of cells per axis.
    """
    if shape[0] < 1 or shape[1] < 1:
        raise GridError(f"grid: shape must be positive, got {shape}")
    cell = ((upper[0] - lower[0]) / shape[0], (upper[1] - lower[1]) / shape[1])
    g = Grid(np.zeros(shape, dtype=bool), tuple(lower), cell, connectivity)  # type: ignore[arg-type]
    blocked = np.array(
        [[not is_free(g.center((i, j))) for j in range(shape[1])] for i in range(shape[0])]
    )
    return Grid(blocked, tuple(lower), cell, connectivity)  # type: ignore[arg-type]
