"""A rumoca DAE translated into one mbd :class:`~mbd.models.Component`.

Every scalar of the DAE becomes a declaration of the component (arrays are scalarised:
``v[2]`` is the variable ``v_2``), every residual an equation, every initial equation an
initial equation, so that :func:`mbd.models.flatten` does the rest: alias elimination,
Pantelides index reduction with dummy derivatives, BLT and state selection.  Top-level
``input`` and ``output`` variables become :class:`~mbd.models.RealInput` and
:class:`~mbd.models.RealOutput` connectors (the System's inputs and outputs); Modelica's
``time`` becomes the state ``modelica_time`` with ``der(modelica_time) = 1`` (the IR's
functions have no time argument), present only when an equation uses it.

What a relation becomes is decided here (:class:`_EventPolicy`):

- a relation of parameters is evaluated before simulation, and the parameters it reads
  become constants of the model (Modelica's ``Evaluate = true``): changing them later
  could not change the decision, so they are no IR parameters;
- a relation ``time < p`` (or ``>=``, ``>``, ``<=``) whose outcome is the same for every
  ``t >= 0`` is decided the same way (a source whose ``startTime`` is 0);
- any other relation of ``time`` and parameters (a Step, Ramp or TorqueStep source's
  ``time < startTime``) is a time event: a :class:`TimeRelation`, a mode of
  :mod:`mbd.events` that keeps its value between events and takes its value after the
  instant ``p`` there (Modelica spec 3.6, section 8.5: a relation of ``time`` is a time
  event, and its value changes only at events).  While flattening, the mode is a
  parameter of the component (piecewise constant is what a parameter is to the structural
  analysis); :func:`mbd.models.modelica.events.with_events` turns it into a mode;
- a relation inside ``noEvent()`` or ``smooth()`` is kept as written (Modelica evaluates it
  literally there);
- any other relation ``a < b`` (of states or algebraic variables) is a state event: a
  :class:`StateRelation`, a mode in the same way, with the variable ``a - b`` added as its
  indicator and a small hysteresis (:data:`HYSTERESIS`);
- a discrete-valued variable that one expression defines at all times (``off = s < 0``)
  is that expression; ``when`` clauses, ``pre``, other discrete variables and clocks are
  refused with the construct, the file and the line: this import does not translate them
  yet.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from mbd.models.component import Component, der
from mbd.models.connectors import RealInput, RealOutput
from mbd.models.modelica.dae import DaeDocument
from mbd.models.modelica.errors import UnsupportedConstruct
from mbd.models.modelica.expressions import ExpressionBuilder, Scope, scalar

__all__ = [
    "TIME_STATE",
    "StateRelation",
    "TimeRelation",
    "Translation",
    "modelica_ir_name",
    "translate",
]

#: The IR state that carries Modelica's ``time`` (``der = 1``, starting at 0).
TIME_STATE = "modelica_time"
#: The IR names of the modes of relations start with this (``modelica_relation_1``).
RELATION_PREFIX = "modelica_relation_"
#: The IR names of the indicators of state relations start with this.
INDICATOR_PREFIX = "modelica_indicator_"
#: The hysteresis of a state relation, in its indicator's unit: ``a < b`` turns true
#: where ``a - b`` crosses ``-HYSTERESIS`` and false where it crosses ``+HYSTERESIS``.
#: Without it, a relation whose indicator jumps with the mode (the ideal diode's curve
#: parameter ``s``) can land on the other side after the event and flip back forever.
HYSTERESIS = 1e-10

_STATE_SELECT = {"Never": "avoid", "Avoid": "avoid", "Default": "default",
                 "Prefer": "prefer", "Always": "prefer"}  # fmt: skip
_VARIABLE_ROLES = ("state", "algebraic", "output", "input")
_PARAMETER_ROLES = ("parameter", "constant")
#: Parts of the DAE that exist only for models with events or clocks.
_EVENT_PARTS = {
    "discrete_real_equations": "a discrete-time (when) equation",
    "model_event_transactions": "a when clause",
    "discrete_value_owners": "a discrete-valued variable (Boolean, Integer or when-assigned)",
    "initial_discrete_values": "a discrete start value",
    "clocks": "a clock",
    "clock_ownerships": "a clocked partition",
    "previous_values": "pre()/previous()",
    "delays": "delay()",
    "structured_roots": "a zero-crossing",
}
# rumoca's own "time_events" table is not read: it lists some of the time relations only
# (the first relation of a Ramp, not its `time < startTime + duration`); every relation
# of time is found in the equations instead, where it is used.


def modelica_ir_name(name: str) -> str:
    """The C identifier of a Modelica name: ``inertia3.w`` -> ``inertia3_w``,
    ``v[1,2]`` -> ``v_1_2``, ``'a b'.c`` -> ``a_b_c``."""
    out = re.sub(r"[^0-9A-Za-z_]+", "_", name.replace("]", "")).strip("_")
    if not out or out[0].isdigit():
        out = "m_" + out
    return out


def _element_names(name: str, dims: list[int]) -> list[str]:
    if not dims:
        return [name]
    return [f"{name}[{','.join(str(k + 1) for k in idx)}]" for idx in np.ndindex(*dims)]


class ModelicaClass(Component):
    """The component a Modelica class is translated into (filled by :func:`translate`)."""


@dataclass
class TimeRelation:
    """A relation ``time < T`` (``<=``, ``>``, ``>=``) of parameters ``T``: one mode.

    ``value`` is the mode's value at ``t = 0`` (1 true, 0 false); ``threshold`` is ``T``
    in the component's parameter symbols, resolved after translation into ``instant``:
    the IR name of a free parameter when ``T`` is one (it stays tunable), else seconds.
    """

    name: str
    op: str  # with time on the left: less, less_equal, greater, greater_equal
    threshold: ca.SX = field(repr=False)
    value: float
    text: str
    where: str
    instant: float | str = 0.0

    def after(self, t: ca.SX, threshold: ca.SX) -> ca.SX:
        """The relation's value just after ``t`` (its right limit): what it holds from an
        event at ``t`` on, so ``time <= T`` is false after the event at ``T``."""
        if self.op in ("less", "less_equal"):
            return ca.if_else(t < threshold, 1.0, 0.0)
        return ca.if_else(t >= threshold, 1.0, 0.0)


@dataclass
class StateRelation:
    """A relation ``a op b`` of variables: one mode, with the indicator ``a - b``.

    ``indicator`` names the variable ``a - b`` added to the component (an output of the
    flattened partition, so that it is a function of the states, inputs, parameters and
    modes).  ``value`` is a guess for ``t = 0``; the initial event iteration decides it.
    The relation changes at ``a - b = -+HYSTERESIS`` (:data:`HYSTERESIS`), not at zero.
    """

    name: str
    op: str
    indicator: str
    value: float
    text: str
    where: str

    def _sign(self) -> float:
        """+1 for ``a < b`` and ``a <= b`` (true below zero), -1 for ``>`` and ``>=``."""
        return 1.0 if self.op in ("less", "less_equal") else -1.0

    def crossing(self, z: ca.SX, m: ca.SX) -> ca.SX:
        """The zero-crossing function: ``z`` moved by the hysteresis away from the side the
        relation holds (``m``), so that it crosses zero where the relation must change."""
        return z + self._sign() * HYSTERESIS * (1.0 - 2.0 * m)

    def after(self, z: ca.SX, m: ca.SX) -> ca.SX:
        """The relation's value where its indicator is ``z`` and its mode ``m``: it changes
        only beyond half the hysteresis, so that re-evaluated in the new mode (an ideal
        diode's ``s`` jumps there) it keeps the value the crossing gave it."""
        w = self._sign() * z  # the relation holds where w < 0
        return ca.if_else(m > 0.5, ca.if_else(w > HYSTERESIS / 2, 0.0, 1.0),
                          ca.if_else(w < -HYSTERESIS / 2, 1.0, 0.0))  # fmt: skip


@dataclass
class Translation:
    """The translated component and what the System's metadata needs about it."""

    component: ModelicaClass
    names: dict[str, str] = field(default_factory=dict)  # IR name -> Modelica name
    observed: list[str] = field(default_factory=list)  # IR names of every variable
    constants: dict[str, float] = field(default_factory=dict)  # evaluated parameters
    decided: list[str] = field(default_factory=list)  # relations decided before simulation
    unchecked_asserts: list[str] = field(default_factory=list)
    uses_time: bool = False
    time_relations: list[TimeRelation] = field(default_factory=list)
    state_relations: list[StateRelation] = field(default_factory=list)


class _EventPolicy:
    """What relations become: constants, modes of time or state events (see the module
    docs)."""

    def __init__(self, tr: _Translator) -> None:
        self.tr = tr

    def fold(self, expr: ca.SX, node: int, what: str) -> float:
        value = self.tr.numeric(expr, node, what)
        self.tr.make_structural(expr)
        return value

    def relation(self, op: str, lhs: ca.SX, rhs: ca.SX, node: int, literal: bool) -> ca.SX:
        from mbd.models.modelica.expressions import _RELATIONS

        text = self.tr.describe(node)
        if self.tr.parameter_only(lhs) and self.tr.parameter_only(rhs):
            value = _RELATIONS[op](self.fold(lhs, node, text), self.fold(rhs, node, text))
            self.tr.decided.append(f"{text} = {str(bool(value)).lower()} (parameters)")
            return ca.SX(float(bool(value)))
        decided = self._time_relation(op, lhs, rhs, node, text, literal)
        if decided is not None:
            return decided
        if literal:
            return ca.SX(_RELATIONS[op](lhs, rhs))
        if op not in ("less", "less_equal", "greater", "greater_equal"):
            raise UnsupportedConstruct(
                f"{self.tr.dae.node_where(node)}: the relation {text} in class "
                f"{self.tr.dae.class_name} tests variables for (in)equality, which has no "
                f"zero crossing to locate as a state event; mbd's Modelica import refuses it "
                f"(Modelica allows it on Reals inside noEvent only, spec 3.6, section 3.5)"
            )
        return self.tr.state_relation(op, lhs, rhs, node, text)

    def _time_relation(
        self, op: str, lhs: ca.SX, rhs: ca.SX, node: int, text: str, literal: bool
    ) -> ca.SX | None:
        """``time op p`` (or ``p op time``): its value when it is the same for all t >= 0,
        else (outside noEvent) the mode of a time event; None for any other relation."""
        t = self.tr.time
        if ca.is_equal(lhs, t) and self.tr.parameter_only(rhs):
            threshold, op_t = rhs, op
        elif ca.is_equal(rhs, t) and self.tr.parameter_only(lhs):
            flip = {"less": "greater", "greater": "less", "less_equal": "greater_equal",
                    "greater_equal": "less_equal"}  # fmt: skip
            if op not in flip:
                return None
            threshold, op_t = lhs, flip[op]
        else:
            return None
        p = self.tr.numeric(threshold, node, text)
        # time runs over [0, stop]: 'time < p' is false throughout when p <= 0, and so on
        outcome = {
            "less": False if p <= 0 else None,
            "greater_equal": True if p <= 0 else None,
            "greater": True if p < 0 else None,
            "less_equal": False if p < 0 else None,
        }.get(op_t)
        if outcome is None:
            if literal or op_t not in ("less", "greater_equal", "greater", "less_equal"):
                return None  # time == p: Modelica allows it inside noEvent only (spec 3.5)
            return self.tr.time_relation(op_t, threshold, p, node, text)
        self.tr.make_structural(threshold)
        self.tr.decided.append(f"{text} = {str(outcome).lower()} for every t >= 0")
        return ca.SX(float(outcome))

    def initial(self, node: int) -> ca.SX:
        return self.tr.initial_mode(node)

    def condition(self, cond: ca.SX, node: int, literal: bool) -> float | None:
        if cond.is_constant():
            return float(float(ca.evalf(cond)) != 0.0)
        if self.tr.parameter_only(cond):
            return float(self.fold(cond, node, self.tr.describe(node)) != 0.0)
        if literal or self.tr.parameter_only(cond, modes=True):
            return None  # kept as an if_else: of modes, it changes at their events only
        raise UnsupportedConstruct(
            f"{self.tr.dae.node_where(node)}: the condition {self.tr.describe(node)} in class "
            f"{self.tr.dae.class_name} changes during simulation and needs events (not "
            f"imported yet)"
        )


class _Translator:
    def __init__(self, dae: DaeDocument) -> None:
        self.dae = dae
        self.comp = ModelicaClass()
        self.out = Translation(self.comp)
        self.decided = self.out.decided
        self.time = ca.SX.sym("time")
        self.builder = ExpressionBuilder(dae, _EventPolicy(self))
        self.symbols: dict[int, np.ndarray] = {}
        self.param_syms: dict[int, int] = {}  # SX hash -> variable index (parameters)
        self.param_elem: dict[int, tuple[int, tuple[int, ...]]] = {}
        self.values: dict[int, float] = {}  # SX hash -> numeric value of a parameter
        self.bindings: dict[int, ca.SX] = {}  # SX hash -> binding of a parameter
        self.structural: set[int] = set()
        self.mode_syms: set[int] = set()  # SX hashes of the modes of relations
        self.indicator_equations: list[tuple[ca.SX, str]] = []  # z_k = lhs - rhs
        self._initial: ca.SX | None = None  # the mode of initial(), once used
        self.evaluated: set[int] = set()  # parameters annotated Evaluate = true, and more
        self.decls: dict[int, Any] = {}  # SX hash -> ParameterDecl
        self._evaluating: set[int] = set()
        self._building: set[int] = set()  # parameters whose bindings are being built
        self.scope = Scope(self.symbols, self.derivatives, self.time, discrete=self.discrete)
        self.discrete_values: dict[int, int] = {}  # variable index -> its value's node
        self._discrete_built: dict[int, np.ndarray] = {}

    # ------------------------------------------------------------ helpers
    def describe(self, node: int) -> str:
        """A short, readable form of an expression node (for messages)."""
        return f"`{_Printer(self.dae).text(node)}`"

    def derivatives(self, index: int) -> np.ndarray:
        base = self.symbols.get(index)
        if base is None:
            raise UnsupportedConstruct(
                f"class {self.dae.class_name}: der() of '{self.dae.variables[index]['name']}', "
                f"which is not a continuous variable"
            )
        out = np.empty(base.shape, dtype=object)
        for idx in np.ndindex(base.shape):
            out[idx] = der(base[idx])
        return out

    def parameter_only(self, expr: ca.SX, modes: bool = False) -> bool:
        """Whether ``expr`` reads parameters only (and, with ``modes``, modes of time
        relations, which are constant between events)."""
        known = self.param_syms.keys() | (self.mode_syms if modes else set())
        return all(s.element_hash() in known for s in ca.symvar(expr))

    def _relation_name(self) -> str:
        count = len(self.out.time_relations) + len(self.out.state_relations)
        return f"{RELATION_PREFIX}{count + 1}"

    def state_relation(self, op: str, lhs: ca.SX, rhs: ca.SX, node: int, text: str) -> ca.SX:
        """The mode standing for ``lhs op rhs``, with the indicator variable ``lhs - rhs``."""
        name = self._relation_name()
        indicator = INDICATOR_PREFIX + name[len(RELATION_PREFIX) :]
        where = self.dae.node_where(node)
        z = self.comp.variable(indicator, "", f"indicator of {text} at {where}")
        self.indicator_equations.append((z - (lhs - rhs), where))
        sym = self.comp.parameter(name, 0.0, "1", f"{text} at {where}", tunable=False)
        self.mode_syms.add(sym.element_hash())
        self.out.state_relations.append(StateRelation(name, op, indicator, 0.0, text, where))
        return sym

    def initial_mode(self, node: int) -> ca.SX:
        """``initial()`` as the mode of the relation ``time < 0``: 1 while
        :func:`mbd.models.flatten` initialises (its parameter value), 0 from the event at
        ``t = 0`` on (Modelica spec 3.6, section 3.7.4: true during initialisation only)."""
        if self._initial is None:
            name = self._relation_name()
            where = self.dae.node_where(node)
            self._initial = self.comp.parameter(name, 1.0, "1", f"initial() at {where}",
                                                tunable=False)  # fmt: skip
            self.mode_syms.add(self._initial.element_hash())
            rel = TimeRelation(name, "less", ca.SX(0.0), 1.0, "`initial()`", where, 0.0)
            self.out.time_relations.append(rel)
        return self._initial

    def time_relation(self, op: str, threshold: ca.SX, p: float, node: int, text: str) -> ca.SX:
        """The mode standing for ``time op threshold`` (``p``: the threshold's value)."""
        name = self._relation_name()
        where = self.dae.node_where(node)
        # its value from t = 0 on (the right limit, as after every event)
        value = float(p > 0.0) if op in ("less", "less_equal") else float(p <= 0.0)
        sym = self.comp.parameter(name, value, "1", f"{text} at {where}", tunable=False)
        self.mode_syms.add(sym.element_hash())
        self.out.time_relations.append(TimeRelation(name, op, threshold, value, text, where))
        return sym

    def numeric(self, expr: ca.SX, node: int, what: str) -> float:
        """The value of a parameter expression at the parameters' values."""
        syms = ca.symvar(expr)
        vals = [self.value(s, node) for s in syms]
        out = ca.substitute(ca.SX(expr), ca.vertcat(*syms), ca.DM(vals)) if syms else expr
        value = float(ca.evalf(out))
        if not math.isfinite(value):
            raise UnsupportedConstruct(
                f"{self.dae.node_where(node)}: {what} evaluates to {value} (class "
                f"{self.dae.class_name})"
            )
        return value

    def value(self, sym: ca.SX, node: int) -> float:
        h = sym.element_hash()
        if h in self.values:
            return self.values[h]
        if h in self._evaluating:
            raise UnsupportedConstruct(
                f"class {self.dae.class_name}: the binding of parameter '{sym}' depends on itself"
            )
        self._evaluating.add(h)
        self.binding(self.param_syms[h])
        value = self.numeric(self.bindings[h], node, f"parameter '{sym}'")
        self._evaluating.discard(h)
        self.values[h] = value
        return value

    def make_structural(self, expr: ca.SX) -> None:
        """The parameters ``expr`` reads (through their bindings) become constants."""
        todo = list(ca.symvar(expr))
        while todo:
            s = todo.pop()
            h = s.element_hash()
            if h in self.structural or h not in self.param_syms:
                continue
            self.structural.add(h)
            todo.extend(ca.symvar(self.bindings.get(h, ca.SX(0))))

    # ------------------------------------------------------------ declarations
    def declare(self) -> None:
        for index, var in enumerate(self.dae.variables):
            role = var["role"]
            if role not in _VARIABLE_ROLES + _PARAMETER_ROLES:
                continue
            scalar_type = self.dae.scalar_type(var)
            if scalar_type not in ("real", "integer", "boolean", "enumeration"):
                continue  # strings and records never reach the equations as numbers
            dims = self.dae.dimensions(var)
            names = _element_names(var["name"], dims)
            syms = np.empty(len(names), dtype=object)
            for k, name in enumerate(names):
                syms[k] = self._declare_one(index, var, name, role)
            self.symbols[index] = syms.reshape(dims) if dims else syms.reshape(())
            if role in _PARAMETER_ROLES:
                for k, idx in enumerate(np.ndindex(*dims) if dims else [()]):
                    h = syms[k].element_hash()
                    self.param_syms[h] = index
                    self.param_elem[h] = (index, idx)

    def _ir_name(self, name: str) -> str:
        ir = modelica_ir_name(name)
        reserved = ir == TIME_STATE or ir.startswith((RELATION_PREFIX, INDICATOR_PREFIX))
        if hasattr(Component, ir) or reserved:
            ir += "_"
        if ir in self.out.names:
            raise UnsupportedConstruct(
                f"class {self.dae.class_name}: '{name}' and '{self.out.names[ir]}' both become "
                f"the C identifier '{ir}'; rename one of them"
            )
        self.out.names[ir] = name
        return ir

    def _declare_one(self, index: int, var: Mapping[str, Any], name: str, role: str) -> ca.SX:
        attrs = var["attributes"]
        ir = self._ir_name(name)
        unit = attrs.get("unit") or ""
        desc = attrs.get("description") or ""
        if role in _PARAMETER_ROLES:
            decl_sym = self.comp.parameter(
                ir, 0.0, unit, desc, tunable=bool(attrs.get("is_tunable"))
            )
            self.decls[decl_sym.element_hash()] = self.comp._params[ir]
            if role == "constant" or attrs.get("evaluable"):
                self.structural.add(decl_sym.element_hash())
            elif self.dae.annotated_evaluate(var):
                self.evaluated.add(decl_sym.element_hash())
            return decl_sym
        self.out.observed.append(ir)
        causality = attrs.get("causality")
        if role == "input" or causality == "input":
            port = self.comp.add(ir, RealInput(unit, desc))
            return port.s
        if causality == "output":
            port = self.comp.add(ir, RealOutput(unit, desc))
            return port.s
        state_select = _STATE_SELECT.get(str(attrs.get("state_select")), "default")
        return self.comp.variable(ir, unit, desc, state_select=state_select)

    def element(self, index: int, node: Any, k: int, what: str) -> ca.SX | None:
        """Element ``k`` of the value of an attribute expression of variable ``index``."""
        if node is None:
            return None
        value = self.builder.build(int(node), self.scope)
        shape = self.symbols[index].shape
        if value.ndim == 0:
            return scalar(value, what)
        if value.shape != shape:
            raise UnsupportedConstruct(
                f"{self.dae.node_where(int(node))}: {what} has shape {value.shape}, the "
                f"variable {shape}"
            )
        return ca.SX(value.reshape(-1)[k])

    def binding(self, index: int) -> None:
        """Build the bindings of parameter ``index`` (all its elements), once: a binding
        that folds a relation of another parameter (inside a function) needs that
        parameter's binding first, so they are built on demand."""
        syms = self.symbols[index]
        if syms.reshape(-1)[0].element_hash() in self.bindings:
            return
        var = self.dae.variables[index]
        if index in self._building:
            raise UnsupportedConstruct(
                f"{self.dae.where(var.get('declaration'))}: the binding of parameter "
                f"'{var['name']}' depends on itself (class {self.dae.class_name})"
            )
        self._building.add(index)
        attrs = var["attributes"]
        node = attrs.get("binding") if attrs.get("binding") is not None else attrs.get("start")
        values = [self.element(index, node, k, f"the binding of '{var['name']}'")
                  for k in range(syms.size)]  # fmt: skip
        self._building.discard(index)
        for sym, e in zip(syms.reshape(-1), values):
            self.bindings[sym.element_hash()] = ca.SX(0.0) if e is None else e

    def evaluate_annotated(self) -> None:
        """Parameters annotated ``Evaluate = true`` become constants of the model, with the
        parameters their bindings read, and so does a non-tunable (``final``) parameter
        bound to such constants only: a ``final L = Lesigma`` of a stray inductance that
        evaluates to 0 must vanish from ``L der(i) = v`` before the structural analysis
        (Modelica spec 3.6, section 18.3: an evaluated parameter's value may be used in
        the symbolic processing; Dymola, whose results are the reference, does so)."""
        reads = {h: [s.element_hash() for s in ca.symvar(self.bindings[h])]
                 for h in self.param_syms}  # fmt: skip
        readers: dict[int, list[int]] = {}
        for h, read in reads.items():
            for r in read:
                readers.setdefault(r, []).append(h)
        todo = list(self.evaluated)
        while todo:  # each parameter enters the worklist once
            for h in readers.get(todo.pop(), []):
                if h in self.evaluated or self.decls[h].tunable or not reads[h]:
                    continue
                if all(r in self.evaluated or r in self.structural for r in reads[h]):
                    self.evaluated.add(h)
                    todo.append(h)
        for h in self.evaluated:
            self.structural.add(h)
            self.make_structural(self.bindings[h])

    def parameters(self) -> None:
        """Bindings (as SX of other parameters) and values of every parameter."""
        for index in self.symbols:
            if self.dae.variables[index]["role"] in _PARAMETER_ROLES:
                self.binding(index)
        self.evaluate_annotated()
        for index, syms in self.symbols.items():
            var = self.dae.variables[index]
            if var["role"] not in _PARAMETER_ROLES:
                continue
            prov = var.get("declaration")
            for sym in syms.reshape(-1):
                h = sym.element_hash()
                decl = self.decls[h]
                where = self.dae.where(prov)
                try:
                    decl.value = self.value(sym, -1)
                except UnsupportedConstruct as exc:
                    raise UnsupportedConstruct(f"{where}: {exc}") from None
                attrs = var["attributes"]
                for bound in ("min", "max"):
                    e = self.element(index, attrs.get(bound), 0, bound) if syms.size == 1 else None
                    if e is not None and self.parameter_only(e):
                        setattr(decl, bound, self.numeric(e, int(attrs[bound]), bound))

    def variables(self) -> None:
        """Start values, fixed and ranges of the unknowns (numbers at the nominal parameters)."""
        for index, syms in self.symbols.items():
            var = self.dae.variables[index]
            if var["role"] not in _VARIABLE_ROLES:
                continue
            attrs = var["attributes"]
            fixed = attrs.get("fixed")
            for k, sym in enumerate(syms.reshape(-1)):
                from mbd.models.component import lookup

                v = lookup(sym)
                start = self.element(index, attrs.get("start"), k, f"the start of '{var['name']}'")
                if start is not None:
                    v.start = self.numeric(start, int(attrs["start"]), f"start of '{var['name']}'")
                if isinstance(fixed, list) and fixed:
                    v.fixed = bool(fixed[k] if len(fixed) == syms.size else fixed[0])
                for bound in ("min", "max"):
                    e = self.element(index, attrs.get(bound), k, bound)
                    if e is not None and self.parameter_only(e):
                        setattr(v, bound, self.numeric(e, int(attrs[bound]), bound))

    # ------------------------------------------------------------ equations
    def discrete(self, index: int) -> np.ndarray | None:
        """The value of a discrete-valued variable defined by one expression at all times
        (``off = s < 0``: its relation becomes a mode), built once; None for others."""
        node = self.discrete_values.get(index)
        if node is None:
            return None
        if index not in self._discrete_built:
            self._discrete_built[index] = self.builder.build(node, self.scope)
        return self._discrete_built[index]

    def _always_defined(self, owner: Mapping[str, Any]) -> tuple[int, int] | None:
        """``(variable, value node)`` of a discrete-value owner that assigns one scalar the
        same expression at all times (no when, no pre), else None."""
        if not isinstance(owner, Mapping):
            return None
        targets, branches = owner.get("targets") or [], owner.get("branches") or []
        if len(targets) != 1 or len(branches) != 1 or owner.get("structure") is not None:
            return None
        branch = branches[0] if isinstance(branches[0], Mapping) else {}
        values = branch.get("values") or []
        if branch.get("activation") != "always" or len(values) != 1:
            return None
        index = targets[0]
        value = values[0].get("value") if isinstance(values[0], Mapping) else None
        if not (isinstance(index, int) and 0 <= index < len(self.dae.variables)):
            return None
        if not isinstance(value, int) or self.dae.dimensions(self.dae.variables[index]):
            return None
        return index, value

    def refuse_events(self) -> None:
        storage = self.dae.storage
        for owner in storage.get("discrete_value_owners") or []:
            defined = self._always_defined(owner)
            if defined is None:
                break  # refused below, with its file and line
            self.discrete_values[defined[0]] = defined[1]
        else:
            storage = {k: v for k, v in storage.items() if k != "discrete_value_owners"}
        for key, what in _EVENT_PARTS.items():
            items = storage.get(key) or []
            if items:
                first = items[0]
                prov = first.get("provenance") if isinstance(first, Mapping) else None
                detail = ""
                if key == "time_events" and isinstance(first.get("instant"), Mapping):
                    inst = first["instant"]
                    detail = f" at t = {inst['num'] / inst['den']:g} s"
                raise UnsupportedConstruct(
                    f"{self.dae.where(prov)}: class {self.dae.class_name} has {what}{detail}, "
                    f"which needs events; mbd's Modelica import does not translate them yet"
                )

    def equations(self) -> tuple[list[tuple[ca.SX, str]], list[tuple[ca.SX, str]]]:
        eqs = [self._residuals(op) for op in self.dae.storage["continuous_equation_operations"]]
        init = [
            self._residuals(op)
            for op in self.dae.storage.get("initialization_equation_operations", [])
        ]
        return [r for group in eqs for r in group], [r for group in init for r in group]

    def _residuals(self, op: Mapping[str, Any]) -> list[tuple[ca.SX, str]]:
        ((kind, body),) = op.items()
        where = self.dae.where(body.get("provenance"))
        if kind == "residual":
            value = self.builder.build(int(body["residual"]), self.scope)
            return [(ca.SX(e), where) for e in value.reshape(-1)]
        if kind == "structured":
            out = []
            view = body.get("scalar_view")
            for node in body["bodies"]:
                if view == "RowMajorProjection":  # an array equation, element by element
                    value = self.builder.build(int(node), self.scope)
                    out += [(ca.SX(e), where) for e in value.reshape(-1)]
                elif view == "BinderSubstitution":  # a for-equation, one per index value
                    for binders in self.builder.binder_values(int(body["domain"]), int(node)):
                        value = self.builder.build(int(node), self.scope.child(binders=binders))
                        out += [(ca.SX(e), where) for e in value.reshape(-1)]
                else:
                    raise UnsupportedConstruct(
                        f"{where}: the structured equation view {view!r} (class "
                        f"{self.dae.class_name}) is not supported by mbd's Modelica import yet"
                    )
            return out
        raise UnsupportedConstruct(
            f"{where}: the equation kind '{kind}' (class {self.dae.class_name}) is not "
            f"supported by mbd's Modelica import yet"
        )

    def asserts(self) -> None:
        for action in self.dae.storage.get("event_actions", []):
            kind = action.get("kind")
            if isinstance(kind, Mapping) and "assert" in kind:
                self.out.unchecked_asserts.append(self.dae.where(action.get("provenance")))
            else:
                self.refuse_action(action)

    def refuse_action(self, action: Mapping[str, Any]) -> None:
        kind = action.get("kind")
        name = next(iter(kind)) if isinstance(kind, Mapping) else kind
        raise UnsupportedConstruct(
            f"{self.dae.where(action.get('provenance'))}: class {self.dae.class_name} has the "
            f"event action '{name}', which needs events (not imported yet)"
        )

    def instants(self) -> None:
        """Each time relation's instant: the name of the free parameter it is (tunable),
        else seconds, the parameters of the expression becoming constants (first, so that
        no relation names a parameter that another one turns into a constant)."""

        def single(rel: TimeRelation) -> ca.SX | None:
            syms = ca.symvar(rel.threshold)
            return syms[0] if len(syms) == 1 and ca.is_equal(syms[0], rel.threshold) else None

        for rel in self.out.time_relations:
            if single(rel) is None:
                self.make_structural(rel.threshold)
        for rel in self.out.time_relations:
            sym = single(rel)
            if sym is not None and sym.element_hash() not in self.structural:
                rel.instant = self.decls[sym.element_hash()].name
            else:
                rel.instant = self.numeric(rel.threshold, -1, rel.text)

    # ------------------------------------------------------------ main
    def run(self) -> Translation:
        self.refuse_events()
        self.declare()
        self.parameters()
        self.variables()
        eqs, init = self.equations()
        eqs += self.indicator_equations
        self.asserts()
        self.instants()
        for h in self.structural:  # evaluated parameters: constants of the model
            decl = self.decls[h]
            decl.binding = ca.SX(decl.value)
            self.out.constants[self.out.names.get(decl.name, decl.name)] = decl.value
        res = [e for e, _ in eqs] + [e for e, _ in init]
        t_var = None
        if res and ca.depends_on(ca.vertcat(*res), self.time):
            t_var = self.comp.variable(TIME_STATE, "s", "Modelica's time", start=0.0, fixed=True)
            self.comp.equation(der(t_var) == 1)
            self.out.uses_time = True
        for group, initial in ((eqs, False), (init, True)):
            for e, where in group:
                if t_var is not None:
                    e = ca.substitute(e, self.time, t_var)
                if e.is_constant():
                    if float(ca.evalf(e)) != 0.0:
                        raise UnsupportedConstruct(
                            f"{where}: an equation of class {self.dae.class_name} reduces to "
                            f"{float(ca.evalf(e)):g} = 0 with its parameters' values"
                        )
                    continue  # 0 = 0: an equation decided entirely by parameters
                (self.comp.initial_equation if initial else self.comp.equation)(e)
                added = self.comp._initial_equations if initial else self.comp._equations
                added[-1].source = where  # flatten's messages name the Modelica line
        return self.out


class _Printer:
    """Readable text of an expression node (messages only; never parsed back)."""

    _OPS = {"add": "+", "subtract": "-", "multiply": "*", "divide": "/", "power": "^",
            "less": "<", "less_equal": "<=", "greater": ">", "greater_equal": ">=",
            "equal": "==", "not_equal": "<>", "and": "and", "or": "or"}  # fmt: skip

    def __init__(self, dae: DaeDocument) -> None:
        self.dae = dae

    def text(self, node: int, depth: int = 0) -> str:
        if depth > 6:
            return "..."
        kind, body = self.dae.node(node)
        if kind == "literal":
            return f"{next(iter(body.values()))}"
        if kind == "coordinate":
            if body == "time":
                return "time"
            ((ref_kind, ref),) = body.items()
            if isinstance(ref, int) and ref_kind not in ("condition",):
                return (
                    str(self.dae.variables[ref]["name"])
                    if ref_kind != "derivative"
                    else (f"der({self.dae.variables[ref]['name']})")
                )
            return ref_kind
        if kind == "binary":
            op = self._OPS.get(body["operator"], body["operator"])
            return (f"{self.text(body['lhs'], depth + 1)} {op} "
                    f"{self.text(body['rhs'], depth + 1)}")  # fmt: skip
        if kind == "unary":
            return f"-{self.text(body['operand'], depth + 1)}"
        if kind in ("builtin", "call"):
            name = body.get("builtin") or self.dae.functions[body["function"]]["name"]
            args = ", ".join(self.text(k, depth + 1) for k in self.dae.operands(node))
            return f"{name}({args})"
        return kind


def translate(dae: DaeDocument) -> Translation:
    """Translate a DAE document into a :class:`Translation` (see the module docs).

    Raises
    ------
    UnsupportedConstruct
        For every construct that needs events, external C code or something else mbd does
        not translate yet, with the file and line of the construct.
    """
    return _Translator(dae).run()
