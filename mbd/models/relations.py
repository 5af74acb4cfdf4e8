"""Relations, modes and when-clauses in component equations: the Modelica event semantics.

Theory and sources: docs/THEORY.md §1.7.  A component author writes, inside
:meth:`~mbd.models.component.Component.build`:

- :func:`if_else` (``if c then a else b``), :func:`abs_`, :func:`sign`, :func:`min_`,
  :func:`max_`: every relation ``a < b``, ``a <= b`` (``a > b``, ``a >= b``) on
  variables in their condition becomes a *held relation*: a whole-number mode of the
  flattened System that keeps its value between events, and a zero-crossing indicator
  ``b - a`` (either direction) at whose crossing the mode is re-evaluated.  So the
  right-hand side is smooth between events and the switching instant is located, as in
  Modelica (Modelica Language Specification 3.6, Sec. 8.5, "Events and synchronization").
  Relations on parameters and modes only are constant between events and stay as they are;
  ``==`` and ``!=`` on real variables are refused (Sec. 3.5).  Modelica 3 expands ``abs``
  and ``sign`` into ``noEvent`` (Sec. 3.7.1); these versions generate events like MSL's
  ``Blocks.Math.Abs(generateEvent=true)``, and ``ca.fabs``/``ca.sign`` are the Modelica 3
  ones;
- :func:`no_event` (Modelica ``noEvent``): the same expression with its relations taken
  literally, no crossing, no mode;
- modes (``Component.mode_variable``), whole-number variables that change only at events, with an
  event equation ``Component.mode_equation(m, expr)`` evaluated at every event, or
  assignments in when-clauses;
- ``Component.when(condition, *actions)`` with :func:`reinit` (a state's new value) and
  :func:`assign` (a mode's new value): the actions happen at the event where the condition
  becomes true (its relations held at their values before the event, evaluated at it);
- :func:`pre` (Modelica ``pre``): a mode's value before the event; of a continuous variable,
  its value at the event (states jump only by :func:`reinit`, which reads values before).

The flattener (:mod:`mbd.models.event_flattening`) turns these into the event partition
of :mod:`mbd.events`.  The module is the surface other front ends (the Modelica importer)
reuse: the markers are SX symbols, found again with :func:`marker`.

Example
-------
>>> from mbd.models.component import Component, der
>>> class Ball(Component):
...     def build(self):
...         e = self.parameter("e", 0.8, "1", "restitution")
...         h = self.variable("h", "m", start=1.0, fixed=True)
...         v = self.variable("v", "m/s", fixed=True)
...         self.equation(der(h) == v)
...         self.equation(der(v) == -9.81)
...         self.when(h < 0, reinit(v, -e * pre(v)))
>>> len(Ball()._whens)
1
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from mbd.models.component import _BUILDING, ModeDecl, Variable, lookup
from mbd.models.errors import DeclarationError

__all__ = [
    "Assign",
    "HeldRelation",
    "PreValue",
    "Reinit",
    "When",
    "abs_",
    "assign",
    "condition",
    "if_else",
    "marker",
    "max_",
    "min_",
    "no_event",
    "pre",
    "reinit",
    "sign",
]

_MARKERS: weakref.WeakValueDictionary[int, HeldRelation | PreValue] = weakref.WeakValueDictionary()
_LOGIC = (ca.OP_AND, ca.OP_OR, ca.OP_NOT)
_ORDER = (ca.OP_LT, ca.OP_LE)


@dataclass(eq=False)
class HeldRelation:
    """A relation ``lhs < rhs`` (or ``<=``) held between events: its marker ``sym``
    stands for its value (0 or 1) in equations; ``indicator = rhs - lhs``."""

    sym: ca.SX
    raw: ca.SX
    indicator: ca.SX
    owner: Any
    index: int

    @property
    def name(self) -> str:
        return (
            f"{self.owner.path.replace('.', '_') + '_' if self.owner.path else ''}rel{self.index}"
        )


@dataclass(eq=False)
class PreValue:
    """``pre(m)`` of a mode: its value before the event (equal to ``m`` between events)."""

    sym: ca.SX
    mode: ModeDecl


@dataclass(frozen=True)
class Reinit:
    """``reinit(x, expr)``: the state ``x`` takes ``expr`` (values before the event)."""

    target: ca.SX
    expr: ca.SX


@dataclass(frozen=True)
class Assign:
    """``m := expr`` in a when-clause: the mode ``m`` takes ``expr``."""

    target: ca.SX
    expr: ca.SX


@dataclass(eq=False)
class When:
    """A when-clause: ``condition`` (relations held) and its actions."""

    condition: ca.SX
    actions: tuple[Reinit | Assign, ...]
    owner: Any
    index: int
    extra: dict = field(default_factory=dict)


def marker(sym: Any) -> HeldRelation | PreValue | None:
    """The held relation or ``pre`` value an SX symbol stands for, or None."""
    s = sym if isinstance(sym, ca.SX) else ca.SX(sym)
    if s.numel() != 1 or not s.is_symbolic():
        return None
    return _MARKERS.get(s.element_hash())


def _owner(what: str) -> Any:
    if not _BUILDING:
        raise DeclarationError(
            f"{what}: relations and pre() are written inside a Component.build(), where "
            "their component is known"
        )
    return _BUILDING[-1]


def _has_variables(e: ca.SX) -> bool:
    return any(isinstance(lookup(s), Variable) or marker(s) is not None for s in ca.symvar(e))


def _held(lhs: ca.SX, rhs: ca.SX, raw: ca.SX) -> ca.SX:
    owner = _owner(f"relation {raw}")
    for rel in owner._relations:
        if ca.is_equal(rel.raw, raw, 64):
            return rel.sym
    index = len(owner._relations)
    rel = HeldRelation(ca.SX.sym(f"rel{index}"), raw, rhs - lhs, owner, index)
    owner._relations.append(rel)
    _MARKERS[rel.sym.element_hash()] = rel
    return rel.sym


def condition(cond: Any) -> ca.SX:
    """``cond`` with each relation on variables replaced by its held marker.

    Logical operators (``ca.logic_and``, ``logic_or``, ``logic_not``) are kept; relations
    on parameters and modes only stay as they are.
    """
    if isinstance(cond, bool):
        raise DeclarationError(
            f"condition {cond!r} is a Python bool; write an SX relation such as `v > 0`"
        )
    c = ca.SX(cond)
    if not c.is_scalar():
        raise DeclarationError(f"a condition must be scalar, got shape {c.shape}")
    return _convert(c, 0)


def _convert(c: ca.SX, depth: int) -> ca.SX:
    if depth > 200:
        raise DeclarationError("condition nests deeper than 200 logical operators")
    if c.is_symbolic() or c.is_constant():
        return c
    if any(c.is_op(op) for op in _LOGIC):
        deps = [_convert(c.dep(i), depth + 1) for i in range(c.n_dep())]
        if c.is_op(ca.OP_NOT):
            return ca.logic_not(deps[0])
        return ca.logic_and(*deps) if c.is_op(ca.OP_AND) else ca.logic_or(*deps)
    if any(c.is_op(op) for op in _ORDER):
        lhs, rhs = c.dep(0), c.dep(1)
        return _held(lhs, rhs, c) if _has_variables(c) else c
    if (c.is_op(ca.OP_EQ) or c.is_op(ca.OP_NE)) and _has_variables(c):
        raise DeclarationError(
            f"relation {c} compares real variables with == or !=, which never holds exactly "
            "at a located event; compare with < or <= (Modelica Spec. Sec. 3.5)"
        )
    return c


def if_else(cond: Any, then: Any, otherwise: Any) -> ca.SX:
    """``if cond then then else otherwise`` with the relations of ``cond`` held (events)."""
    return ca.if_else(condition(cond), then, otherwise)


def abs_(x: Any) -> ca.SX:
    """``|x|`` with an event where ``x`` crosses zero (the slope changes sign there)."""
    x = ca.SX(x)
    return if_else(x >= 0, x, -x)


def sign(x: Any) -> ca.SX:
    """``sign(x)`` (``-1, 0, +1``) with events where ``x`` crosses zero."""
    x = ca.SX(x)
    return if_else(x > 0, 1.0, if_else(x < 0, -1.0, 0.0))


def min_(a: Any, b: Any) -> ca.SX:
    """``min(a, b)`` with an event where ``a - b`` crosses zero."""
    a, b = ca.SX(a), ca.SX(b)
    return if_else(a <= b, a, b)


def max_(a: Any, b: Any) -> ca.SX:
    """``max(a, b)`` with an event where ``a - b`` crosses zero."""
    a, b = ca.SX(a), ca.SX(b)
    return if_else(a >= b, a, b)


def no_event(expr: Any, _depth: int = 0) -> ca.SX:
    """``expr`` with every held relation replaced by the relation itself (Modelica
    ``noEvent``): evaluated literally, no crossing function, no mode."""
    e = ca.SX(expr)
    for _ in range(64):  # a held relation's operands may hold relations themselves
        held = [(s, m) for s in ca.symvar(e) if isinstance(m := marker(s), HeldRelation)]
        if not held:
            return e
        e = ca.substitute([e], [s for s, _ in held], [m.raw for _, m in held])[0]
    raise DeclarationError("no_event(): relations nest deeper than 64 levels")


def pre(x: Any) -> ca.SX:
    """The value before the event: of a mode its previous value, of a continuous variable
    the variable itself (its value at the event; a :func:`reinit` reads values before)."""
    hit = lookup(x)
    if isinstance(hit, Variable):
        return hit.sym
    if not isinstance(hit, ModeDecl):
        raise DeclarationError(
            f"pre({x}): takes a mode (Component.mode_variable) or a variable, got an expression"
        )
    if hit.pre is None:
        hit.pre = PreValue(ca.SX.sym(f"pre({hit.name})"), hit)
        _MARKERS[hit.pre.sym.element_hash()] = hit.pre
    return hit.pre.sym


def reinit(state: Any, expr: Any) -> Reinit:
    """Action of a when-clause: the state ``state`` takes ``expr`` at the event."""
    if not isinstance(lookup(state), Variable):
        raise DeclarationError(f"reinit({state}, ...): the first argument must be a variable")
    return Reinit(ca.SX(state), ca.SX(expr))


def assign(mode: Any, expr: Any) -> Assign:
    """Action of a when-clause: the mode ``mode`` takes ``expr`` at the event."""
    if not isinstance(lookup(mode), ModeDecl):
        raise DeclarationError(f"assign({mode}, ...): the first argument must be a mode")
    return Assign(ca.SX(mode), ca.SX(expr))
