"""The guard of a controller step: what a sampled controller does with values it must not use.

Theory and sources: docs/THEORY.md §18.1.

A controller's state integrates its inputs, so one bad value poisons it for good: a
sensor frame carrying ``inf`` turns a PI integrator into NaN (``inf - inf``) and the
output stays at a limit forever after; ``1e300`` winds it up so far that it takes hours
to unwind.  Every implementation of a controller step applies the same rules, in this
order, so they stay equal to each other (MIL through :class:`mbd.simulation.ModelController`,
the generated C ``<model>_step`` in SIL, HIL and on the target):

1. an input that is not finite (NaN, +-inf) is replaced by its *fallback*: the signal's
   ``safe`` value, else its ``start`` (the input's default), inside its range;
2. a finite input outside the signal's range ``[min, max]`` is clamped to the range;
3. the outputs ``y = G(z, u, p)`` and the update ``z+ = F(z, u, p)`` are computed from the
   guarded inputs; an output that is not finite is replaced by its safe value (0 when
   none is declared), and an update with any non-finite entry is not taken: the state
   keeps its value for that step.

Each replacement is counted (:class:`GuardCounts`).  With finite inputs inside their
ranges nothing changes, to the last bit.  A signal without a declared range is only
checked for finiteness: declare ``min``/``max`` on a controller's inputs (or on the plant
outputs they are wired to) so that an absurd finite value is clamped as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mbd.system import Discrete, ModelError, Signal

__all__ = [
    "COUNTER_DESCRIPTIONS",
    "GuardCounts",
    "GuardError",
    "StepGuard",
    "input_fallback",
    "output_safe",
]


class GuardError(ModelError):
    """A signal whose guard values (range, safe value, start) cannot be used."""


def _check(s: Signal, what: str) -> None:
    for label, v in (("min", s.min), ("max", s.max), ("safe", s.safe), ("start", s.start)):
        if v is not None and not math.isfinite(v):
            raise GuardError(f"{what} '{s.name}': {label} is {v}; it must be a finite number")
    if s.min is not None and s.max is not None and s.min > s.max:
        raise GuardError(f"{what} '{s.name}': range [{s.min}, {s.max}] is inverted")


def input_fallback(s: Signal) -> float:
    """The value that replaces a non-finite input: ``safe``, else ``start``, in range."""
    _check(s, "controller input")
    v = float(s.safe if s.safe is not None else s.start)
    if s.min is not None:
        v = max(v, float(s.min))
    if s.max is not None:
        v = min(v, float(s.max))
    return v


def output_safe(s: Signal) -> float:
    """The value that replaces a non-finite output (and that a watchdog applies)."""
    _check(s, "controller output")
    return 0.0 if s.safe is None else float(s.safe)


@dataclass
class GuardCounts:
    """How often the guard replaced something, since the controller was reset
    (:data:`COUNTER_DESCRIPTIONS` says what each counts)."""

    inputs_replaced: int = 0
    inputs_clamped: int = 0
    states_held: int = 0
    outputs_replaced: int = 0


#: What each counter of :class:`GuardCounts` counts (reports and FMU variables show it).
COUNTER_DESCRIPTIONS = {
    "inputs_replaced": "non-finite inputs replaced by their fallback",
    "inputs_clamped": "finite inputs outside their range [min, max] clamped to it",
    "states_held": "steps whose update was not finite, so the state kept its value",
    "outputs_replaced": "non-finite outputs replaced by their safe value",
}


@dataclass(frozen=True)
class StepGuard:
    """The guard values of one controller, as arrays in I/O order (see the module)."""

    lo: np.ndarray  # input minimum, -inf where none
    hi: np.ndarray  # input maximum, +inf where none
    fallback: np.ndarray
    safe: np.ndarray  # output safe values
    counts: GuardCounts = field(default_factory=GuardCounts)

    @classmethod
    def of(cls, disc: Discrete) -> StepGuard:
        """The guard of a discrete partition (refuses non-finite or inverted values)."""
        fallback = [input_fallback(s) for s in disc.inputs]
        return cls(
            lo=np.array([-np.inf if s.min is None else s.min for s in disc.inputs], float),
            hi=np.array([np.inf if s.max is None else s.max for s in disc.inputs], float),
            fallback=np.array(fallback, float),
            safe=np.array([output_safe(s) for s in disc.outputs], float),
        )

    def inputs(self, u: np.ndarray) -> np.ndarray:
        """Rules 1 and 2: the inputs the step may use (``u`` itself when all are fine)."""
        u = np.asarray(u, dtype=float)
        finite = np.isfinite(u)
        if finite.all() and (u >= self.lo).all() and (u <= self.hi).all():
            return u
        out = np.where(finite, np.clip(np.where(finite, u, 0.0), self.lo, self.hi), self.fallback)
        self.counts.inputs_replaced += int(np.count_nonzero(~finite))
        self.counts.inputs_clamped += int(np.count_nonzero(finite & (out != u)))
        return out

    def outputs(self, y: np.ndarray) -> np.ndarray:
        """Rule 3, outputs: non-finite entries replaced by their safe values."""
        finite = np.isfinite(y)
        if finite.all():
            return y
        self.counts.outputs_replaced += int(np.count_nonzero(~finite))
        return np.where(finite, y, self.safe)

    def state(self, z: np.ndarray, z_next: np.ndarray) -> np.ndarray:
        """Rule 3, state: ``z_next`` when all of it is finite, else ``z`` (counted)."""
        if np.isfinite(z_next).all():
            return z_next
        self.counts.states_held += 1
        return z
