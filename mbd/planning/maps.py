"""Standard planning maps: 2-D polygonal worlds with a start and a goal.

Theory and sources: docs/THEORY.md §15.

``empty``, ``box`` (one obstacle across the straight line), ``clutter`` (several
obstacles), ``maze`` (walls forcing a zig-zag), ``bugtrap`` (a U-shaped trap around the
start that potential fields fall into) and ``narrow_passage`` (a wall with one gap of
width ``0.04`` of the map size, the classic hard case for sampling-based planners).
All maps are 10 x 10 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbd.errors import MbdError
from mbd.planning.collision import PointSpace, Polygon, World

__all__ = ["MAPS", "StandardMap", "UnknownMap", "standard_map"]


class UnknownMap(MbdError, LookupError):
    """A map name that is not one of :data:`MAPS`."""


@dataclass(frozen=True)
class StandardMap:
    """A world with a start and a goal for a point robot."""

    world: World
    start: np.ndarray
    goal: np.ndarray

    @property
    def space(self) -> PointSpace:
        return PointSpace(self.world)


def _box(name: str, *c: float) -> Polygon:
    return Polygon.box(*c, name=name)


def _maps() -> dict[str, tuple[tuple[Polygon, ...], tuple[float, float], tuple[float, float]]]:
    return {
        "empty": ((), (1.0, 1.0), (9.0, 9.0)),
        "box": ((_box("block", 3.0, 3.0, 7.0, 7.0),), (1.0, 1.0), (9.0, 9.0)),
        "clutter": (
            (
                _box("b1", 2.0, 1.5, 3.0, 5.0),
                _box("b2", 4.0, 4.0, 5.5, 8.5),
                _box("b3", 6.5, 1.0, 7.5, 6.0),
                Polygon(np.array([[1.0, 6.5], [2.5, 6.0], [3.0, 8.0], [1.5, 8.5]]), "quad"),
                Polygon(np.array([[7.0, 7.0], [9.0, 7.5], [8.0, 8.5]]), "triangle"),
            ),
            (1.0, 1.0),
            (9.0, 9.0),
        ),
        "maze": (
            (
                _box("wall1", 2.5, 0.0, 3.0, 8.0),
                _box("wall2", 5.0, 2.0, 5.5, 10.0),
                _box("wall3", 7.5, 0.0, 8.0, 8.0),
            ),
            (1.0, 1.0),
            (9.0, 1.0),
        ),
        "bugtrap": (
            (
                _box("back", 6.0, 2.0, 6.5, 8.0),
                _box("top", 3.0, 7.5, 6.5, 8.0),
                _box("bottom", 3.0, 2.0, 6.5, 2.5),
            ),
            (4.5, 5.0),
            (9.0, 5.0),
        ),
        "narrow_passage": (
            (_box("lower wall", 4.8, 0.0, 5.2, 4.8), _box("upper wall", 4.8, 5.2, 5.2, 10.0)),
            (1.0, 8.0),
            (9.0, 8.0),
        ),
    }


MAPS: tuple[str, ...] = tuple(_maps())


def standard_map(name: str) -> StandardMap:
    """The standard map ``name`` (one of :data:`MAPS`)."""
    maps = _maps()
    if name not in maps:
        raise UnknownMap(f"unknown map {name!r}; choose one of {', '.join(MAPS)}")
    obstacles, start, goal = maps[name]
    world = World((0.0, 0.0), (10.0, 10.0), obstacles, name)
    return StandardMap(world, np.array(start), np.array(goal))
