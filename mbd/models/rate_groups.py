"""Rate groups of a model whose sampled components use several periods.

Theory and sources: docs/THEORY.md §1.8.  Flattening (:mod:`mbd.models.flatten`) puts
every sampled component into one discrete partition; when their periods differ, this
module finds the base period, gives each component its :class:`~mbd.system.RateGroup`
and decides how a signal crosses from one group to another.

- **Base period**: the greatest common divisor of the periods and offsets, found on
  their ratios to the smallest of them read as fractions with denominators up to
  :data:`MAX_DENOMINATOR` (to 1e-9 relative).  A period that is no whole multiple of
  such a base (``1 ms`` and ``sqrt(2) ms``) is refused with the numbers named.
- **Groups**: components with one period, offset and group name (``sample(Ts,
  offset=..., group=...)``) are one group, due at base tick ``k`` when ``k mod every ==
  offset``.
- **Rate transitions** follow the synchronous semantics of Modelica's clocks (Modelica
  Language Specification 3.6, chapter 16: ``sample``/``hold``, ``subSample``,
  ``superSample``, ``shiftSample``, ``previous``), in the form the IR's tick order
  (every due group reads the same ``z_k, u_k``) computes deterministically:

  * a reader whose ticks are all ticks of the writer (a slower group reading a faster
    one, ``subSample``) reads the writer's value *at its own tick*: the connection stays
    an equation of the tick;
  * any other reader (a faster group reading a slower one, ``superSample``, or groups
    with offsets that never meet) reads the writer's output *held*: a state of the
    writer's group (``<writer>_held``, starting at the writer's start value, as
    ``hold()`` does before the first tick) takes the writer's value at each of its ticks,
    and readers see it from the next base tick on, until the writer's next tick.  In
    Modelica's terms the reader reads ``previous(superSample(w))`` on the base clock; in
    Lustre's, ``pre(current(w))``.  The value a fast group reads at a tick the slow
    group shares is therefore the one of the slow group's previous tick: no algebraic
    dependence between groups, so the order the groups run in changes no value and a
    multi-tasking target may preempt a slow group (Simulink's deterministic rate
    transition, which delays slow-to-fast data likewise, gives the same guarantee).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import casadi as ca

from mbd.models.component import Component, Variable
from mbd.models.errors import MultirateError
from mbd.system import RateGroup

__all__ = ["MAX_DENOMINATOR", "RatePlan", "plan_rates"]

#: Largest denominator of a period's ratio to the smallest period or offset.
MAX_DENOMINATOR = 1000

#: Relative tolerance of "a whole multiple of the base period".
_TOLERANCE = 1e-9


@dataclass(frozen=True)
class _Rate:
    """One group's schedule in base ticks and its name."""

    every: int
    offset: int
    name: str

    def ticks_within(self, other: _Rate) -> bool:
        """Whether every tick of this group is a tick of ``other``."""
        return self.every % other.every == 0 and self.offset % other.every == other.offset


@dataclass
class _Hold:
    """The held copy of a writer's output that readers of other groups see."""

    name: str
    sym: ca.SX
    writer: Variable
    group: str


@dataclass
class RatePlan:
    """The base period, each sampled component's group and the rate transitions."""

    base: float | None = None
    rates: dict[str, _Rate] = field(default_factory=dict)  # group name -> schedule
    of: dict[int, str] = field(default_factory=dict)  # id(sampling component) -> group
    holds: dict[int, _Hold] = field(default_factory=dict)  # writer hash -> hold
    crossings: list[tuple[Any, Variable, str]] = field(default_factory=list)

    @property
    def multirate(self) -> bool:
        return len(self.rates) > 1 or any(r.every != 1 or r.offset for r in self.rates.values())

    def group_of(self, comp: Component) -> str:
        """The group of a sampled component (or of a connector of one)."""
        return self.of[id(comp.sampled_by)]

    def connect(self, writer: Component, reader: Component, eq: Any) -> None:
        """Record the connection equation ``eq`` (``reader = writer``) of two sampled
        connectors; one that crosses into a group not within the writer's ticks is
        re-pointed at the writer's hold by :meth:`apply_holds`."""
        wg, rg = self.group_of(writer), self.group_of(reader)
        if wg != rg and not self.rates[rg].ticks_within(self.rates[wg]):
            self.crossings.append((eq, writer.var, wg))

    def apply_holds(self, name_of: Any) -> list[_Hold]:
        """Point each recorded crossing's equation at its writer's hold (made once per
        writer, named ``<writer>_held``); returns the holds in order of first use."""
        for eq, writer, group in self.crossings:
            h = writer.sym.element_hash()
            if h not in self.holds:
                name = f"{name_of(writer)}_held"
                self.holds[h] = _Hold(name, ca.SX.sym(name), writer, group)
            hold = self.holds[h]
            eq.residual = eq.lhs - hold.sym
            eq.rhs = hold.sym
        return list(self.holds.values())

    def groups(
        self,
        states: Sequence[tuple[str, Component | str]],
        outputs: Sequence[tuple[str, Component]],
    ) -> tuple[RateGroup, ...]:
        """The IR's rate groups: each state and output in its owner's group (a hold is
        given by its group's name); groups that update nothing read by others are left
        out (their values are computed in the rows of the groups that read them)."""
        if not self.multirate:
            return ()
        members: dict[str, tuple[list[str], list[str]]] = {g: ([], []) for g in self.rates}
        for name, owner in states:
            members[owner if isinstance(owner, str) else self.group_of(owner)][0].append(name)
        for name, owner in outputs:
            members[self.group_of(owner)][1].append(name)
        order = sorted(self.rates.values(), key=lambda r: (r.every, r.offset))
        return tuple(
            RateGroup(
                r.name, r.every, r.offset, tuple(members[r.name][0]), tuple(members[r.name][1])
            )
            for r in order
            if members[r.name][0] or members[r.name][1]
        )


def _ratio(value: float, unit: float) -> Fraction:
    return Fraction(value / unit).limit_denominator(MAX_DENOMINATOR)


def plan_rates(comps: Sequence[Component], model: str) -> RatePlan:
    """The rate plan of the sampled components among ``comps`` (walk order).

    Raises :class:`MultirateError` for periods or offsets that are no whole multiples of
    one base period, and for a group name given to two different schedules.
    """
    samplers = [c for c in comps if c._Ts is not None]
    plan = RatePlan()
    if not samplers:
        return plan
    where = f"model '{model}'"

    def label(c: Component) -> str:
        return f"'{c.path or model}'"

    values = [(c._Ts, c, "period") for c in samplers]
    values += [(c._sample_offset, c, "offset") for c in samplers if c._sample_offset > 0]
    unit = min(v for v, _, _ in values)
    ratios = []
    for v, c, what in values:
        r = _ratio(v, unit)
        if abs(float(r) * unit - v) > _TOLERANCE * v:
            u, uc, uwhat = min(values, key=lambda item: item[0])
            raise MultirateError(
                f"{where}: the sample {what} {v:.12g} s of {label(c)} and the sample {uwhat} "
                f"{u:.12g} s of {label(uc)} have no common base period (their ratio "
                f"{v / unit:.12g} is no fraction of whole numbers up to {MAX_DENOMINATOR}); "
                "choose periods and offsets that are whole multiples of one base period"
            )
        ratios.append(r)
    common = math.lcm(*(r.denominator for r in ratios))
    ticks = [r.numerator * (common // r.denominator) for r in ratios]
    g = math.gcd(*ticks)
    plan.base = unit * g / common
    tick_of = {(id(c), what): n // g for (_, c, what), n in zip(values, ticks)}
    names: dict[tuple[int, int, str | None], str] = {}
    for c in samplers:
        every, offset = tick_of[(id(c), "period")], tick_of.get((id(c), "offset"), 0)
        key = (every, offset, c._rate_group)
        if key not in names:
            name = c._rate_group or f"every_{every}" + (f"_from_{offset}" if offset else "")
            other = plan.rates.get(name)
            if other is not None and (other.every, other.offset) != (every, offset):
                raise MultirateError(
                    f"{where}: rate group '{name}' is given to samples every {other.every} and "
                    f"every {every} base periods ({plan.base:.12g} s); one group has one "
                    f"schedule, name the other group differently ({label(c)})"
                )
            names[key] = name
            plan.rates[name] = _Rate(every, offset, name)
        plan.of[id(c)] = names[key]
    return plan
