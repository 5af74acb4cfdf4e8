"""The uncertainty box ``Q = [lo_1, hi_1] x .. x [lo_m, hi_m]`` of named parameters.

Theory and sources: docs/THEORY.md §13.1.

Example
-------
>>> box = ParameterBox.parse(["q1=0:1", "q2=-2:2"])
>>> box.center.tolist(), box.scaled(2.0).hi.tolist()
([0.5, 0.0], [1.5, 4.0])
"""

from __future__ import annotations

import itertools
import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from mbd.system import ModelError, System

__all__ = ["BoxError", "ParameterBox"]


class BoxError(ModelError):
    """An uncertainty range that is empty, inverted, not finite or malformed."""


@dataclass(frozen=True)
class ParameterBox:
    """Named intervals; ``lo[i] <= hi[i]`` (a point interval fixes the parameter)."""

    names: tuple[str, ...]
    lo: np.ndarray
    hi: np.ndarray

    def __post_init__(self):
        if len(set(self.names)) != len(self.names):
            raise BoxError(f"parameter given twice in {list(self.names)}")
        for n, a, b in zip(self.names, self.lo, self.hi):
            if not (math.isfinite(a) and math.isfinite(b)):
                raise BoxError(f"parameter '{n}': range [{a}, {b}] must be finite")
            if a > b:
                raise BoxError(
                    f"parameter '{n}': range {a:g}:{b:g} is inverted (write LO:HI with LO <= HI)"
                )

    @classmethod
    def from_ranges(cls, ranges: Mapping[str, tuple[float, float]]) -> ParameterBox:
        names = tuple(ranges)
        lo = np.array([float(ranges[n][0]) for n in names])
        hi = np.array([float(ranges[n][1]) for n in names])
        return cls(names, lo, hi)

    @classmethod
    def parse(cls, items: Iterable[str], what: str = "parameter range") -> ParameterBox:
        """Parse ``NAME=LO:HI`` items."""
        ranges: dict[str, tuple[float, float]] = {}
        for item in items:
            name, eq, rng = item.partition("=")
            lo, colon, hi = rng.partition(":")
            name = name.strip()
            if not (eq and colon and name.isidentifier()):
                raise BoxError(f"{what} {item!r}: expected NAME=LO:HI, e.g. q1=0:1")
            if name in ranges:
                raise BoxError(f"{what} {item!r}: parameter '{name}' given twice")
            try:
                ranges[name] = (float(lo), float(hi))
            except ValueError:
                raise BoxError(f"{what} {item!r}: LO and HI must be numbers") from None
            for label, text, value in (("LO", lo, ranges[name][0]), ("HI", hi, ranges[name][1])):
                if not math.isfinite(value):
                    raise BoxError(
                        f"{what} {item!r}: {label} = {text.strip()} of '{name}' is not a finite "
                        f"number (doubles end at {sys.float_info.max:.4g}); give a finite range"
                    )
            if ranges[name][0] > ranges[name][1]:
                raise BoxError(
                    f"{what} {item!r}: the range of '{name}' is inverted (LO > HI); "
                    "write LO:HI with LO < HI"
                )
            if ranges[name][0] == ranges[name][1]:
                raise BoxError(
                    f"{what} {item!r}: the range of '{name}' is empty (LO == HI); give LO < HI "
                    "or write the fixed value into the expression"
                )
        if not ranges:
            raise BoxError(f"no uncertain parameter: give at least one {what} NAME=LO:HI")
        return cls.from_ranges(ranges)

    @classmethod
    def from_system(
        cls, system: System, overrides: Mapping[str, tuple[float, float]] | None = None
    ) -> ParameterBox:
        """Uncertain parameters of a System with their ``min``/``max`` (``overrides`` win)."""
        ranges: dict[str, tuple[float, float]] = {}
        for p in system.parameters:
            if p.uncertain and p.min is not None and p.max is not None:
                ranges[p.name] = (p.min, p.max)
        for n, r in (overrides or {}).items():
            system.parameter(n)
            ranges[n] = r
        if not ranges:
            raise BoxError(
                f"model '{system.name}' has no parameter with a min/max range; "
                "give the uncertain ranges as NAME=LO:HI"
            )
        return cls.from_ranges(ranges)

    @property
    def dim(self) -> int:
        return len(self.names)

    @property
    def center(self) -> np.ndarray:
        return (self.lo + self.hi) / 2

    @property
    def half_width(self) -> np.ndarray:
        return (self.hi - self.lo) / 2

    def scaled(self, k: float) -> ParameterBox:
        """The box scaled by ``k`` about its centre."""
        return ParameterBox(
            self.names, self.center - k * self.half_width, self.center + k * self.half_width
        )

    def scale_of(self, q: np.ndarray) -> np.ndarray:
        """Smallest ``k`` whose scaled box contains each row of ``q`` (inf-norm)."""
        q = np.atleast_2d(q)
        hw = np.where(self.half_width > 0, self.half_width, np.inf)
        d = np.abs(q - self.center) / hw
        d = np.where(np.isnan(d), 0.0, d)
        zero = (self.half_width == 0) & np.any(q != self.center, axis=0, keepdims=True)
        return np.max(np.where(zero, np.inf, d), axis=1)

    def vertices(self) -> np.ndarray:
        return np.array(list(itertools.product(*zip(self.lo, self.hi))), dtype=float)

    def edges(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Pairs of vertices differing in one coordinate (the box's 1-D edges)."""
        out = []
        for i in range(self.dim):
            if self.lo[i] == self.hi[i]:
                continue
            others = [j for j in range(self.dim) if j != i]
            for corner in itertools.product(*[(self.lo[j], self.hi[j]) for j in others]):
                a = np.empty(self.dim)
                a[others] = corner
                b = a.copy()
                a[i], b[i] = self.lo[i], self.hi[i]
                out.append((a, b))
        return out

    def axes(self, n: int | Sequence[int]) -> list[np.ndarray]:
        counts = [n] * self.dim if isinstance(n, int) else list(n)
        return [np.linspace(a, b, c if a < b else 1) for a, b, c in zip(self.lo, self.hi, counts)]

    def point(self, q: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, q)}
