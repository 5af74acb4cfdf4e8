"""The System IR: a flat, causal, hybrid model and the only contract between stages.

A :class:`System` has up to two partitions that exchange signals by name:

- :class:`Continuous` (the plant): ``x' = f(x, u, p)``, ``y = g(x, u, p)``;
- :class:`Discrete` (the controller), sampled every ``Ts`` seconds:
  ``z+ = F(z, u, p)``, ``y = G(z, u, p)``; a multi-rate controller splits its states and
  outputs into :class:`RateGroup` s, each due every ``every`` base ticks from tick
  ``offset``.

Every partition input names either an external input of the system or an output of the
other partition; that name is the wire.  Discrete outputs are held between samples
(zero-order hold), continuous outputs are sampled at the controller's instants.  Every
function takes the full parameter vector ``p`` of the system, in :attr:`System.parameters`
order.  The system serialises to plain JSON (CasADi functions in their own serial form),
and its :attr:`System.hash` identifies the content, so runs can be reproduced and
generators can skip unchanged inputs.

Example
-------
>>> import casadi as ca
>>> x, u, k = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("k")
>>> plant = Continuous.from_sx(
...     states=[Signal("x", unit="m")], inputs=[Signal("u", unit="N")],
...     outputs=[Signal("y", unit="m")], x=x, u=u, p=k, xdot=-k * x + u, y=x)
>>> sys = System("lag", parameters=[Parameter("k", 2.0, unit="1/s")], continuous=plant)
>>> float(sys.continuous.f(1.0, 0.0, 2.0))
-2.0
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import FrozenInstanceError, asdict, dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from mbd.errors import ModelError
from mbd.metadata import Metadata, MetadataError

__all__ = [
    "Continuous",
    "Discrete",
    "ModelError",
    "Parameter",
    "RateGroup",
    "Requirements",
    "Signal",
    "System",
    "InconsistentSystem",
    "input_sources",
    "match_names",
]

IR_VERSION = 1


class InconsistentSystem(ModelError):
    """An inconsistent System IR (bad wiring, wrong dimensions, unknown names)."""


@dataclass(frozen=True)
class Parameter:
    """A model parameter.

    ``min``/``max`` mark it uncertain (the range robust analysis sweeps); ``tunable``
    parameters are exposed by name in generated code (parameter struct, FMU, CAN tuning),
    constant ones may be folded into the code.
    """

    name: str
    value: float
    unit: str = ""
    description: str = ""
    min: float | None = None
    max: float | None = None
    tunable: bool = True

    @property
    def uncertain(self) -> bool:
        return self.min is not None or self.max is not None

    def __post_init__(self) -> None:
        if not math.isfinite(self.value):
            raise InconsistentSystem(f"parameter '{self.name}': value {self.value} is not finite")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise InconsistentSystem(
                f"parameter '{self.name}': range [{self.min}, {self.max}] is inverted"
            )


@dataclass(frozen=True)
class Signal:
    """A named scalar: a state, an input or an output.

    ``start`` is the initial value of a state (or the default of an input);
    ``min``/``max`` are the physical range (used for DBC scaling and saturation);
    ``safe`` is the value an output takes when a target's watchdog trips.
    """

    name: str
    unit: str = ""
    start: float = 0.0
    description: str = ""
    min: float | None = None
    max: float | None = None
    safe: float | None = None


def match_names(patterns: Iterable[str], names: Sequence[str], owner: str) -> set[str]:
    """The ``names`` that any of ``patterns`` (names or ``fnmatch`` patterns, ``*_q6``) match.

    A pattern that matches nothing raises :class:`InconsistentSystem` naming it and
    ``owner`` (``"model 'arm'"``).
    """
    chosen: set[str] = set()
    for pattern in [patterns] if isinstance(patterns, str) else patterns:
        hits = [n for n in names if fnmatch.fnmatchcase(n, str(pattern))]
        if not hits:
            shown = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
            raise InconsistentSystem(
                f"{owner}: no parameter matches '{pattern}'; it has: {shown or '(none)'}"
            )
        chosen.update(hits)
    return chosen


_RELATIONS = {
    ca.OP_LT: ("<", ">"),
    ca.OP_LE: ("<=", ">="),
    ca.OP_EQ: ("==", "=="),
    ca.OP_NE: ("!=", "!="),
}


def _condition_text(cond: ca.SX) -> str:
    """``R > 0`` for CasADi's ``(0<R)``: a relation with its constant side on the right."""
    for op, (sym, flipped) in _RELATIONS.items():
        if cond.is_op(op):
            a, b = cond.dep(0), cond.dep(1)
            if a.is_constant() and not b.is_constant():
                return f"{b} {flipped} {a}"
            return f"{a} {sym} {b}"
    return str(cond)


@dataclass(frozen=True)
class Requirements:
    """Conditions on the parameters that every physically meaningful value set meets.

    Modelica states them as ``assert`` on parameters (Modelica Language Specification 3.5,
    section 8.3.7): a resistance is not negative, a lower limit is not above the upper
    one.  Here ``check(p)`` gives 1 for every condition that holds for the parameter
    vector ``p``; ``conditions`` are their readable forms in IR names, ``reasons`` say why
    each must hold.  Non-finite values are refused before these conditions are evaluated
    (:meth:`System.parameter_problems`).
    """

    conditions: tuple[str, ...]
    reasons: tuple[str, ...]
    check: ca.Function = field(repr=False)

    @classmethod
    def from_sx(
        cls, p: Sequence[ca.SX], items: Sequence[tuple[ca.SX, str]], names: Sequence[str]
    ) -> Requirements | None:
        """Conditions ``items`` (relation, reason) on the symbols ``p``, named ``names``.

        Returns None without conditions; repeated conditions are kept once.
        """
        pv = _vec(p)
        elems = [pv[i] for i in range(pv.numel())]
        known = {e.element_hash() for e in elems}
        named = [ca.SX.sym(n) for n in names]
        texts: dict[str, tuple[ca.SX, str]] = {}
        for cond, reason in items:
            cond = ca.SX(cond)
            if not cond.is_scalar():
                raise InconsistentSystem(f"requirement '{reason}' is not one scalar relation")
            stray = [str(v) for v in ca.symvar(cond) if v.element_hash() not in known]
            if stray:
                raise InconsistentSystem(
                    f"requirement '{reason}' ({cond}) uses {', '.join(stray)}, which are not "
                    "parameters; a requirement is a condition on parameters only"
                )
            shown = ca.substitute([cond], elems, named)[0] if elems else cond
            texts.setdefault(_condition_text(shown), (cond, reason))
        if not texts:
            return None
        conds = [c for c, _ in texts.values()]
        fn = ca.Function("requirements", [pv], [ca.vertcat(*conds)], ["p"], ["ok"])
        return cls(tuple(texts), tuple(r for _, r in texts.values()), fn)

    def violated(self, p: Sequence[float]) -> list[int]:
        """Indices of the conditions that ``p`` does not meet."""
        ok = np.asarray(self.check(np.asarray(p, dtype=float)), dtype=float).ravel()
        return [i for i, v in enumerate(ok) if v != 1.0]

    def to_dict(self) -> dict[str, Any]:
        return {
            "conditions": list(self.conditions),
            "reasons": list(self.reasons),
            "check": self.check.serialize(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Requirements:
        return cls(tuple(d["conditions"]), tuple(d["reasons"]), ca.Function.deserialize(d["check"]))


def _signals(items: Sequence[Signal | str]) -> tuple[Signal, ...]:
    if isinstance(items, str):
        raise InconsistentSystem(f"signals: expected a list of Signal or names, got {items!r}")
    out = tuple(Signal(s) if isinstance(s, str) else s for s in items)
    for s in out:
        if not isinstance(s, Signal):
            raise InconsistentSystem(f"signals: {s!r} is neither a Signal nor a name")
    return out


def _vec(e: ca.SX | Sequence[ca.SX] | None) -> ca.SX:
    if e is None:
        return ca.SX(0, 1)
    if isinstance(e, (list, tuple)):
        return ca.vertcat(*e) if e else ca.SX(0, 1)
    return ca.SX(e)


@dataclass(frozen=True)
class _Partition:
    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]

    def __post_init__(self) -> None:
        # the signal lists are stored as tuples whatever sequence is given: a partition
        # cannot change after construction
        for name in ("states", "inputs", "outputs"):
            object.__setattr__(self, name, _signals(getattr(self, name)))

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.inputs)

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.outputs)

    @property
    def x0(self) -> np.ndarray:
        return np.array([s.start for s in self.states], dtype=float)


@dataclass(frozen=True)
class Continuous(_Partition):
    """The continuous partition: ``f(x, u, p) -> xdot`` and ``g(x, u, p) -> y``.

    With ``events`` (:class:`mbd.events.Events`: zero crossings, modes, re-initialisation,
    time events) both take the mode vector too: ``f(x, u, p, m)``, ``g(x, u, p, m)``.
    """

    f: ca.Function = field(repr=False, default=None)
    g: ca.Function = field(repr=False, default=None)
    events: Any = field(repr=False, default=None)

    @property
    def has_events(self) -> bool:
        return self.events is not None

    @classmethod
    def from_sx(
        cls,
        *,
        states: Sequence[Signal | str],
        inputs: Sequence[Signal | str],
        outputs: Sequence[Signal | str],
        x: Any,
        u: Any,
        p: Any,
        xdot: Any,
        y: Any,
    ) -> Continuous:
        """Build from CasADi SX symbols ``x, u, p`` and expressions ``xdot, y``."""
        x, u, p, xdot, y = map(_vec, (x, u, p, xdot, y))
        f = ca.Function("f", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"], {"cse": True})
        g = ca.Function("g", [x, u, p], [y], ["x", "u", "p"], ["y"], {"cse": True})
        return cls(_signals(states), _signals(inputs), _signals(outputs), f, g)


#: Largest hyperperiod (least common multiple of the groups' ``every``) in base ticks: the
#: generated C counts ticks modulo it in an ``unsigned long``, 32 bits on some targets.
MAX_HYPERPERIOD = 2**31 - 1


@dataclass(frozen=True)
class RateGroup:
    """One rate group of a multi-rate :class:`Discrete` partition.

    The group is due at base tick ``k`` (time ``k Ts``) when ``k mod every == offset``:
    its period is ``every * Ts``, its first run at ``offset * Ts``.  At a tick the outputs
    it lists take their rows of ``G(z_k, u_k, p)`` and the states it lists their rows of
    ``F(z_k, u_k, p)``; the rows of groups not due are held.  Every due group reads the
    same ``z_k`` and ``u_k`` (all outputs are computed before any state is updated, as in
    Simulink's single-tasking mode), so a signal passes from one group to another through
    a state, one period of the writing group late: a deterministic rate transition.
    """

    name: str
    every: int = 1
    offset: int = 0
    states: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise InconsistentSystem(f"rate group {self.name!r}: the name must be a C identifier")
        where = f"rate group '{self.name}'"
        for key in ("every", "offset"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int):
                raise InconsistentSystem(f"{where}: {key} = {v!r} is not a whole number of ticks")
        if not 1 <= self.every <= MAX_HYPERPERIOD:
            raise InconsistentSystem(
                f"{where}: every = {self.every} base ticks; a period is 1 to "
                f"{MAX_HYPERPERIOD} base periods Ts"
            )
        if not 0 <= self.offset < self.every:
            raise InconsistentSystem(
                f"{where}: offset = {self.offset} ticks must lie in [0, every = {self.every})"
            )
        for key in ("states", "outputs"):
            items = getattr(self, key)
            if isinstance(items, str) or not all(isinstance(n, str) for n in items):
                raise InconsistentSystem(f"{where}: {key} must be a list of signal names")
            object.__setattr__(self, key, tuple(items))

    def due(self, tick: int) -> bool:
        """Whether the group runs at base tick ``tick``."""
        return tick % self.every == self.offset

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "every": self.every,
            "offset": self.offset,
            "states": list(self.states),
            "outputs": list(self.outputs),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RateGroup:
        if not isinstance(d, Mapping):
            raise InconsistentSystem(f"rate group {d!r} is not an object")
        unknown = set(d) - {"name", "every", "offset", "states", "outputs"}
        if unknown:
            raise InconsistentSystem(
                f"rate group {d.get('name')!r}: unknown keys {sorted(unknown)}"
            )
        return cls(**d)


@dataclass(frozen=True)
class Discrete(_Partition):
    """The discrete partition, period ``Ts``: ``F(z, u, p) -> z+`` and ``G(z, u, p) -> y``.

    ``rates`` (:class:`RateGroup`) make it multi-rate: ``Ts`` is then the base period and
    every state and output belongs to exactly one group.  Without ``rates`` every state
    and output is updated at every tick (one implicit group).
    """

    Ts: float = 0.0
    F: ca.Function = field(repr=False, default=None)
    G: ca.Function = field(repr=False, default=None)
    rates: tuple[RateGroup, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.rates, (str, RateGroup)):
            raise InconsistentSystem("discrete partition: rates must be a list of RateGroup")
        object.__setattr__(self, "rates", tuple(self.rates))
        for g in self.rates:
            if not isinstance(g, RateGroup):
                raise InconsistentSystem(f"discrete partition: {g!r} is not a RateGroup")

    @property
    def multirate(self) -> bool:
        """Whether the partition has rate groups."""
        return bool(self.rates)

    @property
    def groups(self) -> tuple[RateGroup, ...]:
        """The rate groups, rate-monotonic: shortest period first, then declaration order.

        A single-rate partition has one group ``base`` that owns every state and output.
        """
        if not self.rates:
            return (RateGroup("base", 1, 0, self.state_names, self.output_names),)
        return tuple(sorted(self.rates, key=lambda g: g.every))  # sorted() is stable

    @property
    def hyperperiod(self) -> int:
        """The least common multiple of the groups' ``every``: the schedule's repeat, in ticks."""
        return math.lcm(*(g.every for g in self.groups))

    def state_rows(self, group: RateGroup) -> list[int]:
        """Indices of ``group``'s states in the state vector."""
        return [self.state_names.index(n) for n in group.states]

    def output_rows(self, group: RateGroup) -> list[int]:
        """Indices of ``group``'s outputs in the output vector."""
        return [self.output_names.index(n) for n in group.outputs]

    def check_rates(self, where: str) -> None:
        """Each state and output in exactly one group; names and hyperperiod in range."""
        if not self.rates:
            return
        names = [g.name for g in self.rates]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InconsistentSystem(f"{where}: rate group '{dup[0]}' is declared twice")
        for g in self.rates:
            if not g.states and not g.outputs:
                raise InconsistentSystem(
                    f"{where}: rate group '{g.name}' updates no state and produces no output"
                )
        for kind, declared in (("state", self.state_names), ("output", self.output_names)):
            owner: dict[str, str] = {}
            for g in self.rates:
                for n in getattr(g, kind + "s"):
                    if n not in declared:
                        raise InconsistentSystem(
                            f"{where}: rate group '{g.name}' lists {kind} '{n}', which the "
                            f"discrete partition does not have; its {kind}s are: "
                            f"{', '.join(declared) or '(none)'}"
                        )
                    if n in owner:
                        raise InconsistentSystem(
                            f"{where}: {kind} '{n}' belongs to rate groups '{owner[n]}' and "
                            f"'{g.name}'; give it to one"
                        )
                    owner[n] = g.name
            missing = [n for n in declared if n not in owner]
            if missing:
                raise InconsistentSystem(
                    f"{where}: {kind} '{missing[0]}' belongs to no rate group; every {kind} "
                    "of a multi-rate controller is updated by exactly one group"
                )
        if self.hyperperiod > MAX_HYPERPERIOD:
            raise InconsistentSystem(
                f"{where}: the rate groups repeat every {self.hyperperiod} ticks, more than "
                f"{MAX_HYPERPERIOD}; choose periods with a smaller common multiple"
            )

    @classmethod
    def from_sx(
        cls,
        *,
        Ts: float,
        states: Sequence[Signal | str],
        inputs: Sequence[Signal | str],
        outputs: Sequence[Signal | str],
        z: Any,
        u: Any,
        p: Any,
        z_next: Any,
        y: Any,
        rates: Sequence[RateGroup] = (),
    ) -> Discrete:
        """Build from CasADi SX symbols ``z, u, p`` and expressions ``z_next, y``.

        ``rates`` make the partition multi-rate (``Ts`` is the base period); each group's
        ``z_next`` rows are its states' values after one of its own periods.
        """
        z, u, p, z_next, y = map(_vec, (z, u, p, z_next, y))
        F = ca.Function("F", [z, u, p], [z_next], ["z", "u", "p"], ["z_next"], {"cse": True})
        G = ca.Function("G", [z, u, p], [y], ["z", "u", "p"], ["y"], {"cse": True})
        return cls(_signals(states), _signals(inputs), _signals(outputs), Ts, F, G, tuple(rates))


def _events_from_dict(d: Mapping[str, Any]) -> Any:
    from mbd.events import Events  # mbd.events builds on this module

    return Events.from_dict(d)


def _rates_from_json(items: Any) -> tuple[RateGroup, ...]:
    if not isinstance(items, list):
        raise InconsistentSystem("discrete partition: 'rates' must be a list of rate groups")
    return tuple(RateGroup.from_dict(g) for g in items)


def _rebuild(fields: dict[str, Any]) -> System:
    return System(**fields)


class System:
    """A flat, causal, hybrid model: the IR every stage after modelling consumes.

    A System is immutable: its attributes cannot be assigned, its sequences are tuples,
    its :class:`~mbd.metadata.Metadata` is read-only.  A changed model is a new System
    (:meth:`replace`, :meth:`with_metadata`, :meth:`with_parameters`), so a System's
    :attr:`hash` stays what it was when a stage received it.

    Parameters
    ----------
    name:
        Identifier of the model; used in generated C identifiers, so ``[A-Za-z_][A-Za-z0-9_]*``.
    parameters:
        All parameters, in the order of the ``p`` argument of every function.
    continuous, discrete:
        The partitions (at least one).
    outputs:
        Names of the partition outputs that are the system's outputs (default: all).
    description:
        One line for listings.
    metadata:
        Plain JSON data for later stages, frozen into :class:`~mbd.metadata.Metadata`:
        the keys stages read (``stimuli``, ``duration``, ``gamma_region``, ``equations``,
        ``equation_counts``, ``paths``, ``tracking_error_bound``) are validated and read
        through its typed properties; other keys are kept as they are.
    requirements:
        Conditions every physically meaningful parameter set meets (a resistance is
        positive, a lower limit lies below the upper one); the nominal values must meet
        them, and :meth:`parameter_problems` checks a user's values against them.
    """

    __slots__ = (
        "name",
        "parameters",
        "continuous",
        "discrete",
        "output_names",
        "description",
        "metadata",
        "requirements",
        "_hash",  # computed on first use (a System never changes)
    )

    def __init__(
        self,
        name: str,
        *,
        parameters: Sequence[Parameter] = (),
        continuous: Continuous | None = None,
        discrete: Discrete | None = None,
        outputs: Sequence[str] | None = None,
        description: str = "",
        metadata: Mapping[str, Any] | None = None,
        requirements: Requirements | None = None,
    ) -> None:
        init = object.__setattr__  # the only assignments a System ever gets
        init(self, "name", name)
        init(self, "parameters", tuple(parameters))
        init(self, "continuous", continuous)
        init(self, "discrete", discrete)
        init(self, "description", description)
        self._check_types()
        if not isinstance(metadata, Metadata):
            try:
                metadata = Metadata(metadata)
            except MetadataError as err:
                raise InconsistentSystem(f"model '{name}': {err}") from None
        init(self, "metadata", metadata)
        init(self, "requirements", requirements)
        produced = self._produced()
        init(self, "output_names", tuple(outputs) if outputs is not None else tuple(produced))
        self._check()

    def __setattr__(self, name: str, value: Any) -> None:
        keyword = "outputs" if name == "output_names" else name
        how = f"System.replace({keyword}=...)" if keyword in self._fields() else "System(...)"
        raise FrozenInstanceError(
            f"model '{self.name}' is immutable (setting '{name}'); build a new one with {how}"
        )

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"model '{self.name}' is immutable (deleting '{name}')")

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (self._fields(),))

    def _fields(self) -> dict[str, Any]:
        """The constructor keywords that rebuild this System (the one list of its fields)."""
        return {
            "name": self.name,
            "parameters": self.parameters,
            "continuous": self.continuous,
            "discrete": self.discrete,
            "outputs": self.output_names,
            "description": self.description,
            "metadata": self.metadata,
            "requirements": self.requirements,
        }

    def replace(self, **changes: Any) -> System:
        """A new System with ``changes`` (constructor keywords) and this one's other fields.

        Like :func:`dataclasses.replace`: ``outputs`` are the output names (kept unless
        given), ``metadata`` replaces the whole metadata (:meth:`with_metadata` adds keys).
        The new System is checked as any other; this one does not change.
        """
        fields = self._fields()
        unknown = sorted(set(changes) - set(fields))
        if unknown:  # a call with a wrong keyword: the programmer's TypeError, as in dataclasses
            raise TypeError(
                f"System.replace: unknown field '{unknown[0]}'; the fields are {', '.join(fields)}"
            )
        return System(**{**fields, **changes})

    def with_metadata(self, **entries: Any) -> System:
        """A new System whose metadata has ``entries`` added or replaced (changes the hash)."""
        return self.replace(metadata={**self.metadata, **entries})

    # ----------------------------------------------------------------- structure
    @property
    def partitions(self) -> tuple[_Partition, ...]:
        return tuple(p for p in (self.continuous, self.discrete) if p is not None)

    def _produced(self) -> dict[str, Signal]:
        out: dict[str, Signal] = {}
        for part in self.partitions:
            for s in part.outputs:
                out[s.name] = s
        return out

    @property
    def inputs(self) -> tuple[Signal, ...]:
        """External inputs: partition inputs that no partition produces, in first-use order."""
        produced = self._produced()
        seen: dict[str, Signal] = {}
        for part in self.partitions:
            for s in part.inputs:
                if s.name not in produced and s.name not in seen:
                    seen[s.name] = s
        return tuple(seen.values())

    @property
    def outputs(self) -> tuple[Signal, ...]:
        produced = self._produced()
        return tuple(produced[n] for n in self.output_names)

    @property
    def states(self) -> tuple[Signal, ...]:
        return self.continuous.states if self.continuous else ()

    @property
    def f(self) -> ca.Function:
        return self._require_continuous("f").f

    @property
    def g(self) -> ca.Function:
        return self._require_continuous("g").g

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def p0(self) -> np.ndarray:
        return np.array([p.value for p in self.parameters], dtype=float)

    def parameter(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise InconsistentSystem(
            f"model '{self.name}' has no parameter '{name}'; "
            f"it has: {', '.join(self.parameter_names) or '(none)'}"
        )

    def parameter_vector(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """The ``p`` vector with ``overrides`` (by name) applied; unknown names raise."""
        p = self.p0.copy()
        for name, value in (overrides or {}).items():
            p[self.parameter_names.index(self.parameter(name).name)] = float(value)
        return p

    def with_parameters(self, **values: float) -> System:
        """A copy whose nominal parameter values are replaced (changes the hash)."""
        new = []
        for p in self.parameters:
            new.append(Parameter(**{**asdict(p), "value": float(values.pop(p.name, p.value))}))
        if values:
            self.parameter(next(iter(values)))  # raises with the list of names
        return self.replace(parameters=new)

    def with_tunable(self, tunable: Iterable[str] = (), constant: Iterable[str] = ()) -> System:
        """A copy with the parameters that ``tunable`` matches tunable, ``constant`` constant.

        Both are names or ``fnmatch`` patterns (``"*_hat"``); the hash changes.  Generated
        code keeps tunable parameters by name (parameter struct, FMU, CAN tuning) and folds
        constant ones into its expressions, where zeros and ones cost nothing.  A pattern
        that matches no parameter, or a parameter matched by both, raises
        :class:`InconsistentSystem`.
        """
        where = f"model '{self.name}'"
        on = match_names(tunable, self.parameter_names, where)
        off = match_names(constant, self.parameter_names, where)
        if on & off:
            raise InconsistentSystem(
                f"{where}: parameter '{sorted(on & off)[0]}' is asked to be both tunable and "
                "constant; drop one of the patterns"
            )
        new = [
            replace(p, tunable=p.name in on or (p.tunable and p.name not in off))
            for p in self.parameters
        ]
        return self.replace(parameters=new)

    def parameter_problems(self, values: Mapping[str, float]) -> tuple[list[str], list[str]]:
        """What is wrong with the parameter set that ``values`` give (nominal elsewhere).

        Returns ``(impossible, outside)``: one message per value no physical system has (not
        finite, or a violated :class:`Requirements` condition), and one per value outside
        its parameter's declared range ``[min, max]``.  Unknown names raise, listing the
        parameters.
        """
        impossible, outside = [], []
        for name, value in values.items():
            par = self.parameter(name)
            if not math.isfinite(value):
                impossible.append(f"{name} = {value} is not a finite number")
            elif (par.min is not None and value < par.min) or (
                par.max is not None and value > par.max
            ):
                lo = "-inf" if par.min is None else f"{par.min:g}"
                hi = "inf" if par.max is None else f"{par.max:g}"
                outside.append(
                    f"{name} = {value:g} is outside its declared range [{lo}, {hi}]"
                    + (f" {par.unit}" if par.unit else "")
                )
        if self.requirements is not None and not impossible:
            p = self.parameter_vector(values)
            for i in self.requirements.violated(p):
                text = self.requirements.conditions[i]
                used = [n for n in self.parameter_names if re.search(rf"\b{n}\b", text)]
                at = ", ".join(f"{n} = {p[self.parameter_names.index(n)]:g}" for n in used)
                impossible.append(
                    f"{text} does not hold with {at} ({self.requirements.reasons[i]})"
                )
        return impossible, outside

    def _require_continuous(self, what: str) -> Continuous:
        if self.continuous is None:
            raise InconsistentSystem(f"model '{self.name}' has no continuous partition ({what})")
        return self.continuous

    def _check_types(self) -> None:
        """Each field has its type (an IR read from JSON is as hostile as any input)."""
        if not isinstance(self.name, str):
            raise InconsistentSystem(f"model name {self.name!r} is not a string")
        where = f"model '{self.name}'"
        if not isinstance(self.description, str):
            raise InconsistentSystem(f"{where}: the description is not a string")
        for p in self.parameters:
            if not isinstance(p, Parameter):
                raise InconsistentSystem(f"{where}: {p!r} is not a Parameter")
        for part, kind in ((self.continuous, Continuous), (self.discrete, Discrete)):
            if part is not None and not isinstance(part, kind):
                raise InconsistentSystem(
                    f"{where}: the {kind.__name__.lower()} partition is a "
                    f"{type(part).__name__}, not a {kind.__name__}"
                )

    def _check(self) -> None:
        where = f"model '{self.name}'"
        if not self.name.isidentifier():
            raise InconsistentSystem(f"{where}: the name must be a C identifier")
        if not self.partitions:
            raise InconsistentSystem(f"{where}: needs a continuous or a discrete partition")
        names = [p.name for p in self.parameters]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise InconsistentSystem(f"{where}: duplicate parameters {sorted(dup)}")
        produced: list[str] = []
        for part in self.partitions:
            produced += part.output_names
        dup = {n for n in produced if produced.count(n) > 1}
        if dup:
            raise InconsistentSystem(f"{where}: signals produced twice: {sorted(dup)}")
        for n in self.output_names:
            if n not in produced:
                raise InconsistentSystem(f"{where}: output '{n}' is not produced by any partition")
        np_ = len(self.parameters)
        for part, (fa, fb) in (
            (self.continuous, ("f", "g")),
            (self.discrete, ("F", "G")),
        ):
            if part is None:
                continue
            label = f"{where}, {type(part).__name__.lower()} partition"
            nx, nu, ny = len(part.states), len(part.inputs), len(part.outputs)
            events = getattr(part, "events", None)
            n_in = 3 if events is None else 4  # with events f and g also take the modes m
            for fname, nout in ((fa, nx), (fb, ny)):
                fn = getattr(part, fname)
                if fn is None:
                    raise InconsistentSystem(f"{label}: function {fname} is missing")
                got = [fn.size1_in(i) for i in range(min(fn.n_in(), 3))] + [fn.size1_out(0)]
                want = [nx, nu, np_, nout]
                if fn.n_in() != n_in or got != want:
                    raise InconsistentSystem(
                        f"{label}: {fname} has {fn.n_in()} inputs of sizes {got[:-1]} -> "
                        f"{got[-1]}, expected {n_in} inputs (x/z={want[0]}, u={want[1]}, "
                        f"p={want[2]}" + (")" if events is None else ", m)") + f" -> {want[3]}"
                    )
                if events is not None and fn.size1_in(3) != len(events.modes):
                    raise InconsistentSystem(
                        f"{label}: {fname} takes {fn.size1_in(3)} modes, the events declare "
                        f"{len(events.modes)}"
                    )
            if events is not None:
                events.check(part, [p.name for p in self.parameters], where)
        if self.discrete is not None and not self.discrete.Ts > 0:
            raise InconsistentSystem(f"{where}: discrete sample period Ts must be > 0")
        if self.discrete is not None:
            self.discrete.check_rates(where)
        external = [s.name for s in self.inputs]
        for name in self.metadata.stimuli:
            if name not in external:
                raise InconsistentSystem(
                    f"{where}: metadata['stimuli'] has a series for '{name}', which is not "
                    f"an input of the model; its inputs are: {', '.join(external) or '(none)'}"
                )
        if self.requirements is not None:
            req = self.requirements
            if req.check.size1_in(0) != np_ or req.check.size1_out(0) != len(req.conditions):
                raise InconsistentSystem(
                    f"{where}: the requirements take {req.check.size1_in(0)} parameters and "
                    f"give {req.check.size1_out(0)} conditions, expected {np_} and "
                    f"{len(req.conditions)}"
                )
            bad = req.violated(self.p0)
            if bad:
                raise InconsistentSystem(
                    f"{where}: the parameter values do not meet "
                    + "; ".join(f"{req.conditions[i]} ({req.reasons[i]})" for i in bad)
                )

    # ----------------------------------------------------------------- analysis
    def linear_matrices(
        self,
        x0: Sequence[float] | None = None,
        u0: Sequence[float] | Mapping[str, float] | None = None,
        params: Mapping[str, float] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Jacobians ``(A, B, C, D)`` of the continuous partition (else the discrete one).

        ``x0`` defaults to the states' start values, ``u0`` to the inputs' start values.
        A multi-rate controller alone gives its lifted system over one frame
        (:meth:`frame_linearization`, period ``hyperperiod * Ts``).
        """
        part = self.continuous or self.discrete
        if getattr(part, "events", None) is not None:
            from mbd.events import require_no_events

            require_no_events(self, "linearisation")
        if isinstance(part, Discrete) and part.multirate:
            lifted = self.frame_linearization(z0=x0, u0=u0, params=params)
            return lifted.A, lifted.B, lifted.C, lifted.D
        fa, fb = (part.f, part.g) if self.continuous else (part.F, part.G)
        x = np.asarray(part.x0 if x0 is None else x0, dtype=float)
        if isinstance(u0, Mapping):
            u = np.array([float(u0.get(s.name, s.start)) for s in part.inputs])
        else:
            u = np.array([s.start for s in part.inputs] if u0 is None else u0, dtype=float)
        p = self.parameter_vector(params)
        xs = ca.SX.sym("x", len(part.states))
        us = ca.SX.sym("u", len(part.inputs))
        fx, gx = fa(xs, us, p), fb(xs, us, p)
        lin = ca.Function(
            "linearization",
            [xs, us],
            [ca.jacobian(fx, xs), ca.jacobian(fx, us), ca.jacobian(gx, xs), ca.jacobian(gx, us)],
        )
        A, B, C, D = (m.full() for m in lin(x, u))  # keeps empty shapes such as (n, 0)
        return A, B, C, D

    def linearize(
        self,
        x0: Sequence[float] | None = None,
        u0: Sequence[float] | Mapping[str, float] | None = None,
        params: Mapping[str, float] | None = None,
    ):
        """Linearise the continuous partition about ``(x0, u0)``: a ``control.StateSpace``.

        Inputs and outputs are those of the continuous partition (see
        :meth:`linear_matrices`).  A purely discrete system linearises its discrete
        partition (``dt = Ts``); a multi-rate one gives its lifted system over one frame
        (``dt = hyperperiod * Ts``, inputs and outputs ``name[k]`` per tick ``k``).
        """
        import control

        part = self.continuous or self.discrete
        if not part.inputs:
            raise InconsistentSystem(
                f"model '{self.name}' has no inputs, and python-control cannot hold a "
                "state-space model without inputs; use System.linear_matrices() for A and C"
            )
        if self.continuous is None and self.discrete.multirate:
            lifted = self.frame_linearization(z0=x0, u0=u0, params=params)
            return control.ss(
                lifted.A, lifted.B, lifted.C, lifted.D, lifted.dt, states=list(lifted.states),
                inputs=list(lifted.inputs), outputs=list(lifted.outputs), name=self.name,
            )  # fmt: skip
        A, B, C, D = self.linear_matrices(x0, u0, params)
        dt = self.discrete.Ts if self.continuous is None else 0
        return control.ss(
            A,
            B,
            C,
            D,
            dt,
            states=part.state_names or None,
            inputs=part.input_names or None,
            outputs=part.output_names or None,
            name=self.name,
        )

    def frame_linearization(
        self,
        x0: Sequence[float] | Mapping[str, float] | None = None,
        z0: Sequence[float] | Mapping[str, float] | None = None,
        u0: Sequence[float] | Mapping[str, float] | None = None,
        params: Mapping[str, float] | None = None,
    ):
        """The lifted linear system over one frame of the discrete partition's rate groups,
        closed with the plant if there is one: a :class:`mbd.lifting.FrameLinearization`
        (its ``poles`` are the frame's, period ``hyperperiod * Ts``)."""
        from mbd.lifting import frame_linearization

        return frame_linearization(self, x0, z0, u0, params)

    # ----------------------------------------------------------------- serialisation
    def to_dict(self) -> dict[str, Any]:
        def part_dict(part: _Partition | None, funcs: tuple[str, str]) -> dict | None:
            if part is None:
                return None
            d = {
                "states": [asdict(s) for s in part.states],
                "inputs": [asdict(s) for s in part.inputs],
                "outputs": [asdict(s) for s in part.outputs],
            }
            if isinstance(part, Discrete):
                d["Ts"] = part.Ts
                if part.rates:  # absent when single-rate: same JSON, same hash
                    d["rates"] = [g.to_dict() for g in part.rates]
            for fn in funcs:
                d[fn] = getattr(part, fn).serialize()
            if getattr(part, "events", None) is not None:  # absent without events: same hash
                d["events"] = part.events.to_dict()
            return d

        return {
            "ir_version": IR_VERSION,
            "name": self.name,
            "description": self.description,
            "parameters": [asdict(p) for p in self.parameters],
            "outputs": list(self.output_names),
            "continuous": part_dict(self.continuous, ("f", "g")),
            "discrete": part_dict(self.discrete, ("F", "G")),
            "metadata": self.metadata.to_dict(),
        } | ({"requirements": self.requirements.to_dict()} if self.requirements else {})

    def to_json(self, indent: int | None = 1) -> str:
        return json.dumps(self.to_dict(), indent=indent, sort_keys=True)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> System:
        if d.get("ir_version") != IR_VERSION:
            raise InconsistentSystem(
                f"IR version {d.get('ir_version')!r} is not supported (this mbd reads "
                f"version {IR_VERSION}); regenerate the JSON with this mbd"
            )

        def sigs(items):
            return tuple(Signal(**s) for s in items)

        cont = disc = None
        if d.get("continuous"):
            c = d["continuous"]
            cont = Continuous(
                sigs(c["states"]),
                sigs(c["inputs"]),
                sigs(c["outputs"]),
                ca.Function.deserialize(c["f"]),
                ca.Function.deserialize(c["g"]),
                _events_from_dict(c["events"]) if c.get("events") else None,
            )
        if d.get("discrete"):
            c = d["discrete"]
            disc = Discrete(
                sigs(c["states"]),
                sigs(c["inputs"]),
                sigs(c["outputs"]),
                float(c["Ts"]),
                ca.Function.deserialize(c["F"]),
                ca.Function.deserialize(c["G"]),
                _rates_from_json(c.get("rates", [])),
            )
        return cls(
            d["name"],
            parameters=[Parameter(**p) for p in d["parameters"]],
            continuous=cont,
            discrete=disc,
            outputs=d["outputs"],
            description=d.get("description", ""),
            metadata=d.get("metadata", {}),
            requirements=Requirements.from_dict(d["requirements"])
            if d.get("requirements")
            else None,
        )

    @classmethod
    def from_json(cls, text: str) -> System:
        return cls.from_dict(json.loads(text))

    @property
    def hash(self) -> str:
        """SHA-256 of the canonical JSON: equal content, equal hash (computed once: the
        JSON of an arm with its planned stimuli takes a second)."""
        try:
            return self._hash
        except AttributeError:
            digest = hashlib.sha256(self.to_json(indent=None).encode()).hexdigest()
            object.__setattr__(self, "_hash", digest)
            return digest

    def __repr__(self) -> str:
        parts = []
        if self.continuous:
            parts.append(f"{len(self.continuous.states)} states")
        if self.discrete:
            parts.append(f"{len(self.discrete.states)} discrete states @ Ts={self.discrete.Ts}")
            if self.discrete.rates:
                parts.append(
                    "rate groups " + ", ".join(f"{g.name}/{g.every}" for g in self.discrete.groups)
                )
        return (
            f"System({self.name!r}: {', '.join(parts)}, {len(self.inputs)} inputs, "
            f"{len(self.outputs)} outputs, {len(self.parameters)} parameters)"
        )


def input_sources(system: System, part: Continuous | Discrete) -> list[tuple[str, int]]:
    """Where each input of ``part`` comes from: ``("ext", i)``, ``("disc", j)`` or ``("cont", j)``.

    ``i`` indexes the system's external inputs, ``j`` the other partition's outputs.
    """
    disc, cont = system.discrete, system.continuous
    ext_names = [s.name for s in system.inputs]
    src = []
    for s in part.inputs:
        if disc and part is not disc and s.name in disc.output_names:
            src.append(("disc", disc.output_names.index(s.name)))
        elif cont and part is not cont and s.name in cont.output_names:
            src.append(("cont", cont.output_names.index(s.name)))
        elif s.name in ext_names:
            src.append(("ext", ext_names.index(s.name)))
        else:
            raise InconsistentSystem(f"model '{system.name}': input '{s.name}' is unwired")
    return src
