"""The time relations of an imported class as modes and time events of :mod:`mbd.events`.

The translator (:mod:`mbd.models.modelica.translate`) stands every relation
``time < T`` of the class for a parameter of its component while
:func:`mbd.models.flatten` runs: between events a relation is constant, which is what a
parameter is to alias elimination, BLT and the symbolic solution of the blocks.
:func:`with_time_events` then takes those parameters out of the System's parameter
vector and makes them its modes ``m``: ``f(x, u, p, m)``, ``g(x, u, p, m)``, one
:class:`~mbd.events.TimeEvent` at each ``T`` (hit exactly, without root finding), and the
mode update ``h`` that gives each relation its value after the instant ``t`` of the event
(its right limit, as the Modelica semantics of events prescribes: Modelica Language
Specification 3.6, section 8.5, "Events and Synchronization").  The event iteration of
:mod:`mbd.event_simulation` evaluates ``h`` at ``t = 0`` too, so a changed threshold
parameter gives the right initial value.  No state is re-initialised (``r`` is the
identity) and there are no indicators: time relations need no root finding.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

from mbd.events import TimeEvent, hybrid_continuous
from mbd.models.modelica.translate import TimeRelation
from mbd.system import Signal, System

__all__ = ["with_time_events"]


def with_time_events(system: System, relations: Sequence[TimeRelation]) -> System:
    """``system`` with the parameters named by ``relations`` turned into modes and the
    time events that switch them (see the module docs).

    ``system`` is the flattened System of the translated class; its continuous partition
    has no events yet.  The result has the same states, inputs, outputs and metadata.
    """
    cont = system.continuous
    names = system.parameter_names
    mode_names = [r.name for r in relations]
    kept = [p for p in system.parameters if p.name not in mode_names]
    nx, nu = len(cont.states), len(cont.inputs)
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    p, m, t = ca.SX.sym("p", len(kept)), ca.SX.sym("m", len(relations)), ca.SX.sym("t")
    by_name = {q.name: p[k] for k, q in enumerate(kept)}
    by_name.update({r.name: m[k] for k, r in enumerate(relations)})
    full = ca.vertcat(*[by_name[n] for n in names]) if names else ca.SX(0, 1)
    xdot = cont.f(x, u, full)
    y = cont.g(x, u, full)
    m_next = []
    time_events = []
    for r in relations:
        instant = by_name[r.instant] if isinstance(r.instant, str) else ca.SX(r.instant)
        m_next.append(r.after(t, instant))
        time_events.append(
            TimeEvent(f"{r.name}_event", r.instant, None, f"{r.text} changes ({r.where})")
        )
    modes = [Signal(r.name, "1", r.value, f"{r.text} ({r.where})") for r in relations]
    hybrid = hybrid_continuous(
        states=cont.states,
        inputs=cont.inputs,
        outputs=cont.outputs,
        modes=modes,
        indicators=[],
        x=x,
        u=u,
        p=p,
        m=m,
        xdot=xdot,
        y=y,
        zc=[],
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
