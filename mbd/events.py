"""State and time events of the continuous partition: the hybrid part of the System IR.

A :class:`~mbd.system.Continuous` partition may carry :class:`Events`; its functions then
take the mode vector ``m`` as a fourth argument, ``f(x, u, p, m)`` and ``g(x, u, p, m)``,
and :class:`Events` adds, all CasADi functions of ``(x, u, p, m, t)``:

- ``zc -> z``: the zero-crossing (event indicator) functions, one per :class:`Indicator`.
  A sign change of ``z_i`` in the indicator's ``direction`` (``-1`` falling, ``+1``
  rising, ``0`` either) is a state event, located in time by root finding;
- ``h -> m+``: the mode update.  Modes are discrete-valued (whole numbers, Modelica's
  Integer/Boolean) and piecewise constant between events;
- ``r -> x+``: the state re-initialisation (Modelica ``reinit``), evaluated with the
  updated modes.

:class:`TimeEvent` instants (``start + k period``, in seconds or named parameters) are
hit exactly, without root finding.  At every event (state, time, a controller sample, and
once at the start) the simulator iterates ``m <- h(x, m)``, ``x <- r(x, m)`` until
neither changes (Modelica's event iteration, Otter, Elmqvist and Mattsson, "Hybrid
modeling in Modelica based on the synchronous data flow principle", CACSD 1999, Sec. 4),
so ``h`` and ``r`` must be written to change nothing where the mode is already
consistent: a crossing in the wrong direction, or a second pass, leaves them unchanged.
Indicators may depend on ``m`` (a stuck friction element watches its force, a sliding one
its velocity), as FMI event indicators may depend on discrete states.

Example
-------
>>> import casadi as ca
>>> from mbd.system import Continuous, Parameter, Signal, System
>>> x, e = ca.SX.sym("x", 2), ca.SX.sym("e")
>>> ball = hybrid_continuous(
...     states=[Signal("h", start=1.0), Signal("v")], inputs=[], outputs=["h"], modes=[],
...     indicators=[Indicator("floor", direction=-1)], x=x, u=None, p=e, m=None,
...     xdot=ca.vertcat(x[1], -9.81), y=x[0], zc=x[0],
...     x_next=ca.vertcat(x[0], ca.if_else(x[1] < 0, -e * x[1], x[1])))
>>> System("ball", parameters=[Parameter("e", 0.8)], continuous=ball).continuous.has_events
True
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import casadi as ca

from mbd.system import Continuous, InconsistentSystem, ModelError, Signal

__all__ = [
    "EVENT_ARGS",
    "Events",
    "EventsNotSupported",
    "Indicator",
    "TimeEvent",
    "hybrid_continuous",
    "require_no_events",
]

#: The argument names of every event function, in order.
EVENT_ARGS = ("x", "u", "p", "m", "t")


class EventsNotSupported(ModelError):
    """A stage that cannot handle state or time events was given a model that has them."""


def require_no_events(system: Any, stage: str) -> None:
    """Raise :class:`EventsNotSupported` if ``system``'s continuous partition has events.

    ``stage`` names what refuses (``"FMU export"``); integrating such a model blindly
    would step through its switching surfaces and give a wrong answer without a word.
    """
    cont = getattr(system, "continuous", None)
    if cont is not None and getattr(cont, "events", None) is not None:
        raise EventsNotSupported(
            f"model '{system.name}' has state/time events ({cont.events.summary()}); "
            f"{stage} does not support events yet (issue 17): simulate it with `mbd simulate`"
        )


@dataclass(frozen=True)
class Indicator:
    """A zero-crossing function: its name (a C identifier) and the crossings that count.

    ``direction`` is ``-1`` (falling through zero), ``+1`` (rising) or ``0`` (either).
    """

    name: str
    direction: int = 0
    description: str = ""


@dataclass(frozen=True)
class TimeEvent:
    """Events at ``start + k period`` seconds (``k = 0, 1, ...``; once if ``period`` is None).

    ``start`` and ``period`` are numbers or the names of parameters (read from the run's
    parameter vector, so they can be tuned).
    """

    name: str
    start: float | str = 0.0
    period: float | str | None = None
    description: str = ""

    def resolve(self, parameters: Mapping[str, float]) -> tuple[float, float | None]:
        """``(start, period)`` in seconds, parameter names looked up in ``parameters``."""

        def value(v: float | str | None, what: str) -> float | None:
            if v is None:
                return None
            if isinstance(v, str):
                if v not in parameters:
                    raise InconsistentSystem(
                        f"time event '{self.name}': {what} names parameter '{v}', which the "
                        "model does not have"
                    )
                v = parameters[v]
            return float(v)

        start, period = value(self.start, "start"), value(self.period, "period")
        if not math.isfinite(start) or (
            period is not None and not (math.isfinite(period) and period > 0)
        ):
            raise InconsistentSystem(
                f"time event '{self.name}': start {start} must be finite and period {period} "
                "finite and > 0"
            )
        return start, period


def _fn(name: str, args: Sequence[Any], out: Any, out_name: str) -> ca.Function:
    return ca.Function(name, list(args), [out], list(EVENT_ARGS), [out_name], {"cse": True})


@dataclass(frozen=True)
class Events:
    """Indicators, modes, time events and the event functions ``zc``, ``h``, ``r``."""

    indicators: tuple[Indicator, ...] = ()
    modes: tuple[Signal, ...] = ()
    time_events: tuple[TimeEvent, ...] = ()
    zc: ca.Function = field(repr=False, default=None)
    h: ca.Function = field(repr=False, default=None)
    r: ca.Function = field(repr=False, default=None)

    @property
    def indicator_names(self) -> list[str]:
        return [i.name for i in self.indicators]

    @property
    def mode_names(self) -> list[str]:
        return [s.name for s in self.modes]

    @property
    def m0(self) -> list[float]:
        return [s.start for s in self.modes]

    def summary(self) -> str:
        """``"2 indicators, 1 mode, 0 time events"`` for messages and listings."""

        def n(k: int, word: str) -> str:
            return f"{k} {word}{'' if k == 1 else 's'}"

        return ", ".join(
            [
                n(len(self.indicators), "indicator"),
                n(len(self.modes), "mode"),
                n(len(self.time_events), "time event"),
            ]
        )

    def check(self, cont: Continuous, parameter_names: Sequence[str], where: str) -> None:
        """Raise :class:`InconsistentSystem` unless names, directions and sizes fit."""
        label = f"{where}, events"
        n_parameters = len(parameter_names)
        for te in self.time_events:
            for what, v in (("start", te.start), ("period", te.period)):
                if isinstance(v, str) and v not in parameter_names:
                    raise InconsistentSystem(
                        f"{label}: time event '{te.name}' {what} names parameter '{v}', which "
                        f"the model does not have; it has: {', '.join(parameter_names) or '-'}"
                    )
            te.resolve(dict.fromkeys(parameter_names, 1.0))  # the numbers: finite, period > 0
        names = [i.name for i in self.indicators] + [e.name for e in self.time_events]
        names += [s.name for s in self.modes]
        for name in names:
            if not name.isidentifier():
                raise InconsistentSystem(f"{label}: '{name}' must be a C identifier")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InconsistentSystem(f"{label}: names used twice: {dup}")
        for i in self.indicators:
            if i.direction not in (-1, 0, 1):
                raise InconsistentSystem(
                    f"{label}: indicator '{i.name}' has direction {i.direction!r}; use -1 "
                    "(falling), +1 (rising) or 0 (either)"
                )
        for s in self.modes:
            if not (math.isfinite(s.start) and s.start == round(s.start)):
                raise InconsistentSystem(
                    f"{label}: mode '{s.name}' starts at {s.start}; modes are whole numbers"
                )
        nx, nu, nm = len(cont.states), len(cont.inputs), len(self.modes)
        want_in = [nx, nu, n_parameters, nm, 1]
        for fname, nout in (("zc", len(self.indicators)), ("h", nm), ("r", nx)):
            fn = getattr(self, fname)
            if fn is None:
                raise InconsistentSystem(f"{label}: function {fname} is missing")
            got = [fn.size1_in(i) for i in range(min(fn.n_in(), 5))]
            if fn.n_in() != 5 or got != want_in or fn.size1_out(0) != nout:
                raise InconsistentSystem(
                    f"{label}: {fname} has inputs {got} -> {fn.size1_out(0)}, expected "
                    f"(x={nx}, u={nu}, p={n_parameters}, m={nm}, t=1) -> {nout}"
                )

    def to_dict(self) -> dict[str, Any]:
        return {
            "indicators": [asdict(i) for i in self.indicators],
            "modes": [asdict(s) for s in self.modes],
            "time_events": [asdict(e) for e in self.time_events],
            "zc": self.zc.serialize(),
            "h": self.h.serialize(),
            "r": self.r.serialize(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Events:
        return cls(
            tuple(Indicator(**i) for i in d["indicators"]),
            tuple(Signal(**s) for s in d["modes"]),
            tuple(TimeEvent(**e) for e in d["time_events"]),
            ca.Function.deserialize(d["zc"]),
            ca.Function.deserialize(d["h"]),
            ca.Function.deserialize(d["r"]),
        )


def _vec(e: Any) -> ca.SX:
    if e is None:
        return ca.SX(0, 1)
    if isinstance(e, (list, tuple)):
        return ca.vertcat(*e) if e else ca.SX(0, 1)
    return ca.SX(e)


def hybrid_continuous(
    *,
    states: Sequence[Signal | str],
    inputs: Sequence[Signal | str],
    outputs: Sequence[Signal | str],
    modes: Sequence[Signal | str],
    indicators: Sequence[Indicator | str],
    x: Any,
    u: Any,
    p: Any,
    m: Any,
    xdot: Any,
    y: Any,
    zc: Any,
    m_next: Any = None,
    x_next: Any = None,
    t: Any = None,
    time_events: Sequence[TimeEvent] = (),
) -> Continuous:
    """A continuous partition with events, from CasADi SX symbols and expressions.

    ``x, u, p, m`` (and ``t``, a scalar symbol, if the event functions use time) are the
    symbols; ``xdot`` and ``y`` may use ``m``; ``zc``, ``m_next`` (default: modes
    unchanged) and ``x_next`` (default: no re-initialisation) may use all five.
    """
    x, u, p, m = map(_vec, (x, u, p, m))
    t = ca.SX.sym("t") if t is None else ca.SX(t)
    xdot, y, zc = map(_vec, (xdot, y, zc))
    m_next = m if m_next is None else _vec(m_next)
    x_next = x if x_next is None else _vec(x_next)
    args = (x, u, p, m, t)
    opts = {"cse": True}
    f = ca.Function("f", [x, u, p, m], [xdot], ["x", "u", "p", "m"], ["xdot"], opts)
    g = ca.Function("g", [x, u, p, m], [y], ["x", "u", "p", "m"], ["y"], opts)

    def signals(items: Sequence[Signal | str]) -> tuple[Signal, ...]:
        return tuple(s if isinstance(s, Signal) else Signal(str(s)) for s in items)

    events = Events(
        tuple(i if isinstance(i, Indicator) else Indicator(str(i)) for i in indicators),
        signals(modes),
        tuple(time_events),
        _fn("zc", args, zc, "z"),
        _fn("h", args, m_next, "m_next"),
        _fn("r", args, x_next, "x_next"),
    )
    return Continuous(signals(states), signals(inputs), signals(outputs), f, g, events)
