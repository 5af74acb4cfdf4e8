"""Flattening of modes, held relations and when-clauses into the event partition.

Theory and sources: docs/THEORY.md §1.7.  :func:`flatten_events` takes the components'
declarations (:mod:`mbd.models.relations`) and the solved continuous partition (every
variable as an expression of the states, inputs, parameters and modes) and returns the
parts of :func:`mbd.events.hybrid_continuous`:

- the mode vector ``m``: the declared modes, then one mode per held relation (its value,
  0 or 1, between events), then one *fired* flag per when-clause, then one per
  when-clause holding its condition's value before the event (Modelica's
  ``pre(condition)`` within the event iteration);
- one indicator per held relation, ``rhs - lhs``, either direction;
- the mode update ``h``, one pass of the event iteration, evaluated with the modes before
  it: a held relation takes the value of its relation there; the other modes change only
  in a pass where no relation changed (*settled*), else keep their values: a when-clause
  fires where its condition holds but did not before the event (its rising edge); a
  declared mode takes its :meth:`~mbd.models.component.Component.mode_equation` or the
  assignment of the first fired when-clause, else keeps its value;
- the re-initialisation ``r``, which sees the updated modes: a state targeted by a
  :func:`~mbd.models.relations.reinit` of a fired clause takes its expression.

So a mode changes only from a solution in which every relation agrees with the Reals it
is evaluated on, never from a relation held from the configuration of the pass before:
where the equations read a relation on a variable that depends on the modes (a clutch's
``sa > F_S`` in MSL ``PartialFriction``'s ``startForward``), a friction element whose
speed reverses would otherwise start sliding on the sliding configuration's ``sa``
(Otter, Elmqvist and Mattsson, CACSD 1999, Sec. 3.2; Modelica Language Specification
3.6, Sec. 8.6).  Where the relations alone cycle, the event iteration's cycle resolution
picks their consistent set (docs/DESIGN.md, "Events").  After a clause fires, its
condition before the event is the condition, so it cannot fire twice at one event.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from mbd.events import Indicator
from mbd.models.component import Component, lookup
from mbd.models.errors import DeclarationError
from mbd.models.relations import Assign, HeldRelation, PreValue, Reinit, marker, no_event
from mbd.system import Signal

__all__ = ["FlatEvents", "declares_events", "flatten_events", "literal", "pre_to_modes"]


@dataclass
class FlatEvents:
    """The event parts of a flattened continuous partition (see the module docs)."""

    modes: list[Signal] = field(default_factory=list)
    m: list[ca.SX] = field(default_factory=list)
    indicators: list[Indicator] = field(default_factory=list)
    zc: list[ca.SX] = field(default_factory=list)
    m_next: list[ca.SX] = field(default_factory=list)
    x_next: list[ca.SX] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)

    def expressions(self, x: Sequence[ca.SX]) -> list[ca.SX]:
        """The indicators, mode updates and the re-initialisations that change a state of
        ``x`` (the others are the state itself): what a live state may be needed by."""
        moved = [e for e, s in zip(self.x_next, x) if not ca.is_equal(e, s)]
        return self.zc + self.m_next + moved


def declares_events(comps: Sequence[Component]) -> bool:
    """Whether any of ``comps`` declares modes, held relations or when-clauses (held
    relations that end up unused leave a partition without events: see
    :func:`flatten_events`)."""
    return any(c._modes or c._relations or c._whens for c in comps)


def pre_to_modes(expr: ca.SX) -> ca.SX:
    """``expr`` with ``pre(m)`` replaced by ``m`` (equal between events, and the value before
    the event inside the mode update)."""
    pres = [(s, m) for s in ca.symvar(expr) if isinstance(m := marker(s), PreValue)]
    if not pres:
        return expr
    return ca.substitute([expr], [s for s, _ in pres], [m.mode.sym for _, m in pres])[0]


def literal(expr: ca.SX, comps: Sequence[Component]) -> ca.SX:
    """``expr`` with relations taken literally and modes at their start values (for the
    consistent initialisation, which has no modes yet)."""
    e = pre_to_modes(no_event(expr))
    modes = [d for c in comps for d in c._modes.values()]
    if not modes:
        return e
    return ca.substitute([e], [d.sym for d in modes], [ca.SX(d.start) for d in modes])[0]


def _used_relations(comps: Sequence[Component], equations: Sequence[ca.SX]) -> list:
    """The held relations that the equations, when-clauses and mode equations use (also
    through the operands of other used relations), in declaration order."""
    roots = list(equations)
    for c in comps:
        roots += [e for _, e in c._mode_equations]
        roots += [w.condition for w in c._whens]
        roots += [a.expr for w in c._whens for a in w.actions]
    used: set[int] = set()
    todo = [s for e in roots for s in ca.symvar(ca.SX(e))]
    while todo:
        s = todo.pop()
        rel = marker(s)
        if isinstance(rel, HeldRelation) and s.element_hash() not in used:
            used.add(s.element_hash())
            todo += ca.symvar(rel.raw)
    return [r for c in comps for r in c._relations if r.sym.element_hash() in used]


def flatten_events(
    comps: Sequence[Component],
    ir_name: Callable[[str], str],
    resolve: Callable[[ca.SX], ca.SX],
    states: Sequence[ca.SX],
    start: tuple[np.ndarray, np.ndarray, np.ndarray],
    args: tuple[ca.SX, ca.SX, ca.SX],
    printer: Callable[..., list[str]],
    equations: Sequence[ca.SX],
) -> FlatEvents:
    """The event parts of the continuous components ``comps``.

    ``resolve`` writes an expression in the states, inputs, parameters and modes (the
    flattened solution); ``states`` are the state symbols; ``start`` the state, input and
    parameter values at the start and ``args`` their symbols ``(x, u, p)``;
    ``equations`` the solved right-hand sides and outputs, whose held relations (and those
    of the when-clauses and mode equations) become modes; a relation wrapped in
    :func:`~mbd.models.relations.no_event` everywhere does not.
    """
    out = FlatEvents()
    declared = [d for c in comps for d in c._modes.values()]
    whens = [w for c in comps for w in c._whens]
    relations = _used_relations(comps, equations)

    def resolved(e: ca.SX) -> ca.SX:
        return pre_to_modes(resolve(pre_to_modes(e)))

    def fresh(e: ca.SX) -> ca.SX:  # its relations evaluated at the event
        return resolved(no_event(e))

    for d in declared:
        out.modes.append(Signal(ir_name(d.path), d.unit, d.start, d.description))
        out.m.append(d.sym)
    for r in relations:
        where = f"{r.owner.path or 'the model'}"
        text = printer(r.raw)[0]
        out.modes.append(Signal(ir_name(r.name), "1", 0.0, f"held relation {text} ({where})"))
        out.m.append(r.sym)
        out.indicators.append(Indicator("zc_" + ir_name(r.name), 0, f"crossing of {text}"))
        out.zc.append(resolved(r.indicator))
    fired, before = [], []
    for w in whens:
        path = f"{w.owner.path.replace('.', '_') + '_' if w.owner.path else ''}when{w.index}"
        sym = ca.SX.sym(path)
        fired.append(sym)
        text = printer(no_event(w.condition))[0]
        out.modes.append(Signal(ir_name(path), "1", 0.0, f"when {text} fired at this event"))
        out.m.append(sym)
        actions = []
        for a in w.actions:
            t, e = printer(a.target, a.expr)
            actions.append(f"reinit({t}, {e})" if isinstance(a, Reinit) else f"{t} := {e}")
        out.lines.append(f"when {text}: " + "; ".join(actions))
    for w, sym in zip(whens, fired):
        before.append(ca.SX.sym(sym.name() + "_before"))
        text = printer(no_event(w.condition))[0]
        out.modes.append(Signal(ir_name(before[-1].name()), "1", 0.0, f"{text} before the event"))
        out.m.append(before[-1])
    # modes, in order: declared, relations, fired flags, conditions before the event
    settled = ca.SX(1.0)
    for r in relations:
        settled = ca.logic_and(settled, fresh(r.raw) == r.sym)
    conditions = [fresh(w.condition) for w in whens]
    edges = [ca.logic_and(settled, ca.logic_and(c, ca.logic_not(b)))
             for c, b in zip(conditions, before)]  # fmt: skip
    equations = {id(d): e for c in comps for d, e in c._mode_equations}
    for d in declared:
        assigned = [
            (k, a) for k, w in enumerate(whens) for a in w.actions
            if isinstance(a, Assign) and lookup(a.target) is d
        ]  # fmt: skip
        if id(d) in equations and assigned:
            raise DeclarationError(
                f"mode '{d.path}' has a mode_equation() and is assigned in a when-clause; "
                "give it one definition"
            )
        if id(d) in equations:
            out.m_next.append(ca.if_else(settled, fresh(equations[id(d)]), d.sym))
            out.lines.append(f"{d.path} = {printer(no_event(equations[id(d)]))[0]} at events")
            continue
        value = d.sym
        for k, a in reversed(assigned):  # the first clause that fires wins
            value = ca.if_else(edges[k], fresh(a.expr), value)
        out.m_next.append(value)
    out.m_next += [fresh(r.raw) for r in relations]
    out.m_next += edges
    out.m_next += [ca.if_else(settled, c, b) for c, b in zip(conditions, before)]
    # re-initialisation (r sees the updated modes: fired flags of this event)
    index = {s.element_hash(): i for i, s in enumerate(states)}
    x_next = list(states)
    for k, w in enumerate(whens):
        seen = set()
        for a in w.actions:
            if not isinstance(a, Reinit):
                continue
            target = resolved(a.target)
            var = lookup(a.target)
            i = index.get(target.element_hash()) if target.is_symbolic() else None
            if i is None:
                raise DeclarationError(
                    f"reinit({var.path}, ...): '{var.path}' is not a state of the flattened "
                    f"model (it is {printer(target)[0]}); reinit a variable that stays a state"
                )
            if i in seen:
                raise DeclarationError(f"when-clause reinitialises '{var.path}' twice")
            seen.add(i)
            if any(isinstance(marker(s), PreValue) for s in ca.symvar(a.expr)):
                raise DeclarationError(
                    f"reinit({var.path}, ...) uses pre() of a mode; the re-initialisation "
                    "sees the modes after the event: use the mode itself"
                )
            x_next[i] = ca.if_else(fired[k], fresh(a.expr), x_next[i])
    out.x_next = x_next
    # start values of the held relations: their relations at the start
    x0, u0, p0 = start
    m = ca.vertcat(*out.m)
    rel_values = ca.vertcat(*[fresh(r.raw) for r in relations])
    fn = ca.Function("relations_at_start", [*args, m], [rel_values])
    m0 = np.array([s.start for s in out.modes], dtype=float)
    n_decl = len(declared)
    for _ in range(len(relations) + 1):
        values = np.array(fn(x0, u0, p0, m0), dtype=float).ravel()
        if np.array_equal(values, m0[n_decl : n_decl + len(relations)]):
            break
        m0[n_decl : n_decl + len(relations)] = values
    for i in range(len(relations)):
        s = out.modes[n_decl + i]
        out.modes[n_decl + i] = Signal(s.name, s.unit, float(m0[n_decl + i]), s.description)
    # and the conditions before the first event: the conditions at the start
    cond_fn = ca.Function("conditions_at_start", [*args, m], [ca.vertcat(*conditions)])
    held = np.array(cond_fn(x0, u0, p0, m0), dtype=float).ravel() if whens else []
    first = len(out.modes) - len(whens)
    for i, value in enumerate(held):
        s = out.modes[first + i]
        out.modes[first + i] = Signal(s.name, s.unit, float(value != 0), s.description)
    return out
