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
  holds when the indicator is re-evaluated in the new mode).

This is the Modelica semantics of relations outside ``noEvent``: their value changes at
events only (Modelica Language Specification 3.6, section 8.5, "Events and
Synchronization").  The event iteration of :mod:`mbd.event_simulation` evaluates ``h``
at ``t = 0`` too, which gives every mode its initial value.  No state is re-initialised
(``r`` is the identity).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

from mbd.events import Indicator, TimeEvent, hybrid_continuous
from mbd.models.modelica.translate import StateRelation, TimeRelation
from mbd.system import Signal, System

__all__ = ["with_events"]


def with_events(
    system: System,
    time_relations: Sequence[TimeRelation],
    state_relations: Sequence[StateRelation] = (),
) -> System:
    """``system`` with the parameters named by the relations turned into modes, and the
    time events and indicators that switch them (see the module docs).

    ``system`` is the flattened System of the translated class; its continuous partition
    has no events yet, and its outputs include the indicator variables of
    ``state_relations``, which the result drops from them.  The states, inputs, other
    outputs and the metadata stay as they are.
    """
    cont = system.continuous
    names = system.parameter_names
    relations = [*time_relations, *state_relations]
    mode_names = [r.name for r in relations]
    kept = [p for p in system.parameters if p.name not in mode_names]
    nx, nu = len(cont.states), len(cont.inputs)
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    p, m, t = ca.SX.sym("p", len(kept)), ca.SX.sym("m", len(relations)), ca.SX.sym("t")
    by_name = {q.name: p[k] for k, q in enumerate(kept)}
    by_name.update({r.name: m[k] for k, r in enumerate(relations)})
    full = ca.vertcat(*[by_name[n] for n in names]) if names else ca.SX(0, 1)
    xdot = cont.f(x, u, full)
    y_all = cont.g(x, u, full)
    out_index = {n: k for k, n in enumerate(cont.output_names)}
    indicator_names = {r.indicator for r in state_relations}
    outputs = [s for s in cont.outputs if s.name not in indicator_names]
    y = [y_all[out_index[s.name]] for s in outputs]
    m_next, time_events, zc, indicators = [], [], [], []
    for r in time_relations:
        instant = by_name[r.instant] if isinstance(r.instant, str) else ca.SX(r.instant)
        m_next.append(r.after(t, instant))
        time_events.append(
            TimeEvent(f"{r.name}_event", r.instant, None, f"{r.text} changes ({r.where})")
        )
    for k, r in enumerate(state_relations, start=len(time_relations)):
        z = y_all[out_index[r.indicator]]
        zc.append(r.crossing(z, m[k]))
        m_next.append(r.after(z, m[k]))
        indicators.append(Indicator(r.indicator, 0, f"{r.text} ({r.where})"))
    modes = [Signal(r.name, "1", r.value, f"{r.text} ({r.where})") for r in relations]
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
        t=t,
        time_events=time_events,
    )
    return System(
        system.name,
        parameters=kept,
        continuous=hybrid,
        discrete=system.discrete,
        outputs=system.output_names,
        description=system.description,
        metadata=dict(system.metadata),
        requirements=system.requirements,
    )
