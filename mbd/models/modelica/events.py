"""The relations of an imported class as modes, time events and indicators of
:mod:`mbd.events`.

The translator (:mod:`mbd.models.modelica.translate`) stands every relation of the class
that changes during simulation for a parameter of its component while
:func:`mbd.models.flatten` runs: between events a relation is constant, which is what a
parameter is to alias elimination, BLT and the symbolic solution of the blocks.
:func:`with_events` then takes those parameters out of the System's parameter vector and
makes them its modes ``m``: ``f(x, u, p, m)``, ``g(x, u, p, m)``, and

- for a relation ``time < T`` (a :class:`~mbd.models.modelica.translate.TimeRelation`),
  one :class:`~mbd.events.TimeEvent` at ``T`` (hit exactly, without root finding); the
  mode update ``h`` gives the relation its value after the instant ``t`` of the event,
  its right limit;
- for a relation ``a < b`` of variables (a
  :class:`~mbd.models.modelica.translate.StateRelation`), the indicator ``a - b`` (an
  output of the flattened partition, so a function of ``x, u, p, m``), crossings in either
  direction, and ``h`` giving the relation its value at the located crossing (with a
  hysteresis of :data:`~mbd.models.modelica.translate.HYSTERESIS`, so that the value
  holds when the indicator is re-evaluated in the new mode);
- for a ``when`` clause (a :class:`~mbd.models.modelica.translate.WhenClause`), a fired
  flag and a mode holding ``pre()`` of its condition: ``h`` sets the flag where the
  condition, evaluated with the relations' values at the event (``h``'s own update of
  their modes), holds and its ``pre()`` does not (its rising edge, Modelica's ``edge``);
  never at the initial event unless the condition is ``initial()`` (spec 3.6, section
  8.6: when-clauses are not active during initialisation);
- for a discrete Integer or Boolean (a
  :class:`~mbd.models.modelica.translate.DiscreteMode`), its value from the first clause
  that fires, evaluated with the values before the event (``pre(v)`` is ``v`` there)
  and the relations' values at it; ``pre(v)`` of a variable ``v`` defined at all times
  is a mode that takes ``v`` at every pass, so the iteration ends where ``pre(v) = v``;
- ``r`` re-initialises the targets of ``reinit`` and the discrete Reals (states with
  ``der = 0``) of the clauses that fired, with the values before the event and the modes
  after it.

One pass of ``h`` (:func:`_event_pass`) updates the relations, and the discrete variables
(the ``pre()`` modes, the discrete Integers and Booleans, the fired flags, ``initial()``)
only where no relation changed in it: the discrete variables change from a solution in
which every relation agrees with the Reals it is evaluated on, never from a relation
evaluated in the configuration of the pass before (a friction element whose velocity
reverses would otherwise start sliding on the sliding element's torque, not the stuck
one's).  Where the relations alone cycle (a mixed system with more than one candidate),
the event iteration's cycle resolution picks the consistent set.

This is the Modelica semantics of relations outside ``noEvent`` and of when-clauses:
relations change their value at events only (Modelica Language Specification 3.6,
section 8.5, "Events and Synchronization"), and at an event the equations are solved
with the ``pre`` values of the previous pass until no discrete variable changes (the
event iteration of :mod:`mbd.event_simulation`, which evaluates ``h`` at ``t = 0`` too
and so gives every relation its initial value).
"""

from __future__ import annotations

import casadi as ca

from mbd.events import Indicator, TimeEvent, hybrid_continuous
from mbd.models.modelica.translate import StateRelation, TimeRelation, Translation, WhenClause
from mbd.system import Discrete, InconsistentSystem, Signal, System

__all__ = ["with_events"]


def _previous_condition(w: WhenClause) -> str:
    """The mode holding ``pre()`` of the condition of the when-clause ``w``."""
    return f"{w.name}_condition"


def _event_pass(
    m: ca.SX,
    relations: list[TimeRelation | StateRelation],
    relations_next: list[ca.SX],
    initial: str | None,
    discrete_next: list[ca.SX],
    held: list[ca.SX],
) -> ca.SX:
    """The mode update of one pass of the event iteration: the relations take their
    values ``relations_next`` (evaluated with the Reals of the modes ``m``), and the
    discrete variables (after the relations in ``m``) take ``discrete_next`` only where
    every relation already had its value, else ``held`` (their values, no clause fired).

    So a discrete variable changes only from a solution in which the relations agree
    with the Reals they are evaluated on (Modelica's mixed system of the pass, solved
    here by iterating the relations with the ``pre`` values fixed), never from a relation
    evaluated in the configuration of the previous pass: a friction element whose
    velocity reverses becomes stuck, and only starts sliding forward where the stuck
    element's torque, not the backward sliding one's, exceeds the break-away torque
    (Otter, Elmqvist and Mattsson, CACSD 1999, Sec. 3.2; MLS 3.6, section 8.6).
    ``initial()`` (the relation named ``initial``) is a discrete variable in this sense:
    it stays true until the relations at ``t = 0`` are solved, so that the discrete
    variables take their initial values with it.
    """
    settled = ca.SX(1.0)
    for k, (r, value) in enumerate(zip(relations, relations_next)):
        if r.name != initial:
            settled = ca.logic_and(settled, value == m[k])
    out = [
        ca.if_else(settled, value, m[k]) if r.name == initial else value
        for k, (r, value) in enumerate(zip(relations, relations_next))
    ]
    out += [ca.if_else(settled, new, old) for new, old in zip(discrete_next, held)]
    return ca.vertcat(*out) if out else ca.SX(0, 1)


def with_events(system: System, tr: Translation) -> System:
    """``system`` with the parameters that stand for relations, discrete variables and
    fired flags turned into modes, and the time events, indicators, mode update and
    re-initialisation of the translation ``tr`` (see the module docs).

    ``system`` is the flattened System of the translated class; its continuous partition
    has no events yet, and its outputs include the variables of ``tr.event_variables``
    (indicators, conditions, values), which the result drops from them.  The states,
    inputs, other outputs and the metadata stay as they are.
    """
    cont = system.continuous
    names = system.parameter_names
    relations = [*tr.time_relations, *tr.state_relations]
    modes = [Signal(r.name, "1", r.value, f"{r.text} ({r.where})") for r in relations]
    modes += [Signal(d.name, "1", d.value, f"the discrete variable {d.text} ({d.where})")
              for d in tr.discrete_modes]  # fmt: skip
    modes += [Signal(w.name, "1", 0.0, f"when {w.text} fired ({w.where})") for w in tr.whens]
    modes += [Signal(_previous_condition(w), "1", 0.0, f"pre() of the condition {w.text} "
                     f"({w.where})") for w in tr.whens]  # fmt: skip
    mode_names = [s.name for s in modes]
    kept = [p for p in system.parameters if p.name not in mode_names]
    nx, nu = len(cont.states), len(cont.inputs)
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    p, m, t = ca.SX.sym("p", len(kept)), ca.SX.sym("m", len(modes)), ca.SX.sym("t")
    by_name = {q.name: p[k] for k, q in enumerate(kept)}
    by_name.update({name: m[k] for k, name in enumerate(mode_names)})

    def full(values: dict[str, ca.SX]) -> ca.SX:
        merged = {**by_name, **values}
        return ca.vertcat(*[merged[n] for n in names]) if names else ca.SX(0, 1)

    xdot = cont.f(x, u, full({}))
    y_all = cont.g(x, u, full({}))
    out_index = {n: k for k, n in enumerate(cont.output_names)}
    hidden = set(tr.event_variables)
    outputs = [s for s in cont.outputs if s.name not in hidden]
    y = [y_all[out_index[s.name]] for s in outputs]
    relations_next, time_events, zc, indicators = [], [], [], []
    for r in tr.time_relations:
        instant = by_name[r.instant] if isinstance(r.instant, str) else ca.SX(r.instant)
        relations_next.append(r.after(t, instant))
        time_events.append(
            TimeEvent(f"{r.name}_event", r.instant, None, f"{r.text} changes ({r.where})")
        )
    initial = by_name[tr.initial] if tr.initial else ca.SX(0.0)
    for k, r in enumerate(tr.state_relations, start=len(tr.time_relations)):
        z = y_all[out_index[r.indicator]]
        zc.append(r.crossing(z, m[k]))
        # in the first pass at t = 0 (initial() true) as written: a relation at its
        # threshold there (a clutch's fn <= 0 with fn = 0) has no value to keep yet
        relations_next.append(ca.if_else(initial != 0, r.literal(z), r.after(z, m[k])))
        indicators.append(Indicator(r.indicator, 0, f"{r.text} ({r.where})"))
    # the partition's variables with the relations at their values at the event, but
    # initial() at its value in this pass: true in the first pass at t = 0, which is
    # Modelica's initialisation (spec 3.6, section 8.6), so that the discrete variables
    # defined at all times take their initial values there (a friction element that
    # starts sliding: startForward = ... or initial() and w > 0)
    fresh = cont.g(
        x, u, full({r.name: v for r, v in zip(relations, relations_next) if r.name != tr.initial})
    )
    edges, conditions = [], []
    for w in tr.whens:
        condition = fresh[out_index[w.condition]] != 0
        conditions.append(ca.if_else(condition, 1.0, 0.0))
        if w.initial:
            edges.append(initial)
        else:
            rising = ca.logic_and(condition, by_name[_previous_condition(w)] == 0)
            edges.append(ca.if_else(ca.logic_and(rising, initial == 0), 1.0, 0.0))
    discrete_next = []
    for d in tr.discrete_modes:
        value = fresh[out_index[d.always]] if d.always else by_name[d.name]
        for k, var in reversed(d.updates):  # the first clause that fires wins
            value = ca.if_else(edges[k] != 0, fresh[out_index[var]], value)
        discrete_next.append(value)
    n_relations, n_discrete, n_whens = len(relations), len(tr.discrete_modes), len(tr.whens)
    held = [m[n_relations + k] for k in range(n_discrete)] + [ca.SX(0.0)] * n_whens
    held += [m[n_relations + n_discrete + n_whens + k] for k in range(n_whens)]
    m_next = _event_pass(m, relations, relations_next, tr.initial,
                         [*discrete_next, *edges, *conditions], held)  # fmt: skip
    # r: the values before the event (x), with the modes after it
    m_after = ca.SX.sym("m_after", len(modes))
    after = cont.g(x, u, full({n: m_after[k] for k, n in enumerate(mode_names)}))
    flags = {w.name: m_after[mode_names.index(w.name)] for w in tr.whens}
    state_index = {n: k for k, n in enumerate(cont.state_names)}
    x_next = [x[k] for k in range(nx)]
    for ri in reversed(tr.reinits):  # where two clauses fire at once, the first wins
        k = state_index.get(ri.state)
        if k is None:
            raise InconsistentSystem(
                f"{ri.where}: '{system.metadata.get('paths', {}).get(ri.state, ri.state)}' is "
                f"re-initialised but is no state of the flattened model (its states: "
                f"{', '.join(cont.state_names)}); give it stateSelect = StateSelect.always"
            )
        flag = flags[tr.whens[ri.when].name]
        x_next[k] = ca.if_else(flag != 0, after[out_index[ri.value]], x_next[k])
    x_next = ca.substitute([ca.vertcat(*x_next) if nx else ca.SX(0, 1)], [m_after], [m])[0]
    hybrid = hybrid_continuous(
        states=cont.states,
        inputs=cont.inputs,
        outputs=outputs,
        modes=modes,
        indicators=indicators,
        x=x,
        u=u,
        p=p,
        m=m,
        xdot=xdot,
        y=y,
        zc=zc,
        m_next=m_next,
        x_next=x_next,
        t=t,
        time_events=time_events,
    )
    return System(
        system.name,
        parameters=kept,
        continuous=hybrid,
        discrete=_on_parameters(system.discrete, names, kept),
        outputs=system.output_names,
        description=system.description,
        metadata=dict(system.metadata),
        requirements=system.requirements,
    )


def _on_parameters(discrete: Discrete | None, names: list[str], kept: list) -> Discrete | None:
    """A clocked partition (:mod:`~mbd.models.modelica.clocked`) on the parameter vector
    without the modes: it reads what changes at events through its inputs, never a mode."""
    if discrete is None:
        return None
    z, u = ca.SX.sym("z", len(discrete.states)), ca.SX.sym("u", len(discrete.inputs))
    p = ca.SX.sym("p", len(kept))
    by_name = {q.name: p[k] for k, q in enumerate(kept)}
    modes = ca.SX.sym("m", len(names))
    full = ca.vertcat(*[by_name.get(n, modes[k]) for k, n in enumerate(names)]) if names else p
    z_next, y = discrete.F(z, u, full), discrete.G(z, u, full)
    if ca.depends_on(ca.vertcat(z_next, y), modes):
        raise InconsistentSystem("the discrete partition reads a mode of the continuous one")
    return Discrete.from_sx(Ts=discrete.Ts, states=discrete.states, inputs=discrete.inputs,
                            outputs=discrete.outputs, z=z, u=u, p=p, z_next=z_next, y=y,
                            rates=discrete.rates)  # fmt: skip
