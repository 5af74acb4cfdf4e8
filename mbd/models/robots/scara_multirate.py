"""The SCARA pick-and-place cell under a multi-rate cascade (docs/THEORY.md §9.3).

``scara_cascade_multirate``
    The plant, plan and gains of ``scara_pick_place``
    (:func:`~mbd.models.robots.pick_place.scara_cell`); the controller runs each loop of
    every joint's cascade (:mod:`~mbd.models.robots.servo`) at its own rate, as a servo
    drive does, in three rate groups of one discrete partition (base period 100 us):

    - ``current`` (10 kHz, every tick): ``u = sat(K_pi (i_ref - i) + I_i + k_e N q')``,
      the current PI with back-calculation anti-windup, integrated over 100 us;
    - ``speed`` (1 kHz, every 10 ticks): the velocity I-P loop on the held speed
      reference and feed-forward torque; it holds ``i_ref`` for the current loop;
    - ``position`` (500 Hz, every 20 ticks, first at tick 5 = 0.5 ms, so that it never
      shares a tick with the speed loop): ``v_ref = q'_ref + K_pp (q_ref - q)`` and the
      computed-torque feed-forward ``tau_ff`` of the nominal model, both held.

    A signal passes from a slower loop to a faster one through a state of the slower
    group (``i_ref``, ``v_ref``, ``tau_ff``), so each faster loop sees it one period of
    the slower loop late, whatever order the groups run in (:class:`mbd.system.RateGroup`).

``scara_cascade_components``
    The same controller built from sampled components
    (:mod:`~mbd.models.robots.servo_components`: a current, speed and position loop per
    joint and the feed-forward, each sampled at its own rate) and flattened: the rate
    groups and the held signals (``<loop>_<signal>_held``) come from the periods, offsets
    and connections (:mod:`mbd.models.rate_groups`), and the model simulates bit for bit
    as ``scara_cascade_multirate``.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from mbd.models.component import Component
from mbd.models.connectors import RealInput, RealOutput
from mbd.models.flatten import flatten
from mbd.models.robots.pick_place import SCARA_DRIVES, ScaraCell, scara_cell, scara_feed_forward
from mbd.models.robots.servo import current_law, position_law, velocity_law
from mbd.models.robots.servo_components import CurrentLoop, PositionLoop, SampledLaw, SpeedLoop
from mbd.system import Discrete, RateGroup, Signal, System

__all__ = ["BASE_PERIOD", "RATES", "scara_cascade_components", "scara_cascade_multirate"]

#: The base period: the current loop's [s].
BASE_PERIOD = 1e-4

#: ``(group, every, offset)`` in base ticks: 10 kHz, 1 kHz, 500 Hz.
RATES = (("current", 1, 0), ("speed", 10, 0), ("position", 20, 5))


def scara_cascade_multirate() -> System:
    """The SCARA cell with a 10 kHz / 1 kHz / 500 Hz cascade (see the module docstring)."""
    cell = scara_cell()
    arm, n, names = cell.arm, cell.arm.n, cell.arm.joint_names
    every = {g: e for g, e, _ in RATES}
    T = {g: e * BASE_PERIOD for g, e in every.items()}
    q_ref, qd_ref, qdd_ref = (ca.SX.sym(s, n) for s in ("q_ref", "qd_ref", "qdd_ref"))
    qm, qdm, im = (ca.SX.sym(s, n) for s in ("q_meas", "qd_meas", "i_meas"))
    I_i, I_v, i_ref, v_ref, tau_ff = (
        ca.SX.sym(s, n) for s in ("I_i", "I_v", "i_ref", "v_ref", "tau_ff")
    )
    tau_new = scara_feed_forward(cell, q_ref, qd_ref, qdd_ref)
    volts, next_ = [], {k: [] for k in ("I_i", "I_v", "i_ref", "v_ref", "tau_ff")}
    for j, (d, g) in enumerate(zip(cell.drives, cell.gains)):
        u_j, rate_i = current_law(i_ref=i_ref[j], i=im[j], qd=qdm[j], I_i=I_i[j], gains=g, drive=d)
        i_new, rate_v, _ = velocity_law(
            v_ref=v_ref[j], qd_ref=qd_ref[j], tau_ff=tau_ff[j], qd=qdm[j], I_v=I_v[j],
            gains=g, drive=d,
        )  # fmt: skip
        volts.append(u_j)
        next_["I_i"].append(I_i[j] + T["current"] * rate_i)
        next_["I_v"].append(I_v[j] + T["speed"] * rate_v)
        next_["i_ref"].append(i_new)
        next_["v_ref"].append(position_law(q_ref=q_ref[j], qd_ref=qd_ref[j], q=qm[j], I_p=None,
                                           gains=g))  # fmt: skip
        next_["tau_ff"].append(tau_new[j])

    effort = [link.effort_unit for link in arm.links]
    units = [link.unit for link in arm.links]
    hold = [i0 * dr.N * dr.k_t for i0, dr in zip(cell.i0, SCARA_DRIVES)]
    states = {
        "I_i": [Signal(f"I_i{j + 1}", "V", dr.R * cell.i0[j], f"joint {k} current-loop integrator")
                for j, (dr, k) in enumerate(zip(SCARA_DRIVES, names))],
        "I_v": [Signal(f"I_v{j + 1}", effort[j], description=f"joint {k} velocity-loop integrator")
                for j, k in enumerate(names)],
        "i_ref": [Signal(f"i_ref{j + 1}", "A", cell.i0[j], f"joint {k} current reference (held)")
                  for j, k in enumerate(names)],
        "v_ref": [Signal(f"v_ref{j + 1}", f"{units[j]}/s", 0.0,
                         f"joint {k} speed reference (held)") for j, k in enumerate(names)],
        "tau_ff": [Signal(f"tau_ff{j + 1}", effort[j], hold[j],
                          f"joint {k} feed-forward torque (held)") for j, k in enumerate(names)],
    }  # fmt: skip
    owner = {"current": ("I_i",), "speed": ("I_v", "i_ref"), "position": ("v_ref", "tau_ff")}
    rates = [
        RateGroup(
            group,
            every_,
            offset,
            states=[s.name for key in owner[group] for s in states[key]],
            outputs=[s.name for s in cell.volts] if group == "current" else [],
        )
        for group, every_, offset in RATES
    ]
    order = ("I_i", "I_v", "i_ref", "v_ref", "tau_ff")
    ctrl = Discrete.from_sx(
        Ts=BASE_PERIOD,
        states=[s for key in order for s in states[key]],
        inputs=cell.refs + cell.measured,
        outputs=cell.volts,
        z=ca.vertcat(I_i, I_v, i_ref, v_ref, tau_ff),
        u=ca.vertcat(q_ref, qd_ref, qdd_ref, qm, qdm, im),
        p=cell.tab.vector,
        z_next=ca.vertcat(*[e for key in order for e in next_[key]]),
        y=ca.vertcat(*volts),
        rates=rates,
    )
    return System(
        "scara_cascade_multirate",
        parameters=cell.tab.parameters,
        continuous=cell.plant,
        discrete=ctrl,
        description="SCARA pick-and-place: DC drives + arm, per-joint cascades at 10 kHz "
        "(current), 1 kHz (speed) and 500 Hz (position, with computed-torque feed-forward)",
        metadata=cell.metadata("scara_cascade_multirate", __doc__.split("\n\n")[1].strip()),
    )


class ScaraCascadeController(Component):
    """The cell's controller from sampled components: per joint a :class:`CurrentLoop`
    (group ``current``), :class:`SpeedLoop` (``speed``) and :class:`PositionLoop`
    (``position``), and one :class:`SampledLaw` for the computed-torque feed-forward
    (``position``); the cell's parameters are declared at the top, under their names in
    the cell, and bound into the loops."""

    def __init__(self, cell: ScaraCell, **modifiers: Any) -> None:
        self.cell = cell
        super().__init__(**modifiers)

    def build(self) -> None:
        cell, n = self.cell, self.cell.arm.n
        schedule = {g: (every * BASE_PERIOD, offset * BASE_PERIOD) for g, every, offset in RATES}
        self.sample(BASE_PERIOD, group="current")
        top = {
            par.name: self.parameter(par.name, par.value, par.unit, par.description)
            for par in cell.tab.parameters
        }
        for sig in cell.refs + cell.measured:
            self.add(sig.name, RealInput(sig.unit, sig.description, start=sig.start,
                                         min=sig.min, max=sig.max))  # fmt: skip
        outs = [self.add(s.name, RealOutput(s.unit, s.description)) for s in cell.volts]
        syms = {k: ca.SX.sym(k, n) for k in ("q_ref", "qd_ref", "qdd_ref")}
        tau = scara_feed_forward(cell, syms["q_ref"], syms["qd_ref"], syms["qdd_ref"])
        flat = [syms[k][j] for k in ("q_ref", "qd_ref", "qdd_ref") for j in range(n)]
        used = {s.name() for s in ca.symvar(ca.vertcat(*tau))}
        hold = [i0 * dr.N * dr.k_t for i0, dr in zip(cell.i0, SCARA_DRIVES)]
        effort = [link.effort_unit for link in cell.arm.links]
        ff = self.add("feed_forward", SampledLaw(
            schedule["position"][0], offset=schedule["position"][1], group="position",
            inputs=[(s.name, s.unit, s.start) for s in cell.refs],
            outputs=[(f"tau_ff{j + 1}", effort[j], hold[j]) for j in range(n)],
            law=lambda ins: ca.substitute(tau, flat, ins),
            parameters={p.name: (p.value, p.unit, cell.tab[p.name])
                        for p in cell.tab.parameters if p.name in used},
            **{name: top[name] for name in used if name in top},
        ))  # fmt: skip
        for sig in cell.refs:
            self.connect(self._subs[sig.name], ff._subs[sig.name])
        for j, (dr, k) in enumerate(zip(SCARA_DRIVES, cell.arm.joint_names)):
            bound = {
                loop: {name: top[f"{name}_{k}"] for name, _, _ in loop.PARAMETERS}
                for loop in (CurrentLoop, SpeedLoop, PositionLoop)
            }
            unit = cell.arm.links[j].unit
            cur = self.add(f"current_{k}", CurrentLoop(
                schedule["current"][0], group="current", I_start=dr.R * cell.i0[j], unit=unit,
                **bound[CurrentLoop],
            ))  # fmt: skip
            spd = self.add(f"speed_{k}", SpeedLoop(
                schedule["speed"][0], offset=schedule["speed"][1], group="speed",
                i_start=cell.i0[j], effort=effort[j], unit=unit, **bound[SpeedLoop],
            ))  # fmt: skip
            pos = self.add(f"position_{k}", PositionLoop(
                schedule["position"][0], offset=schedule["position"][1], group="position",
                unit=unit, **bound[PositionLoop],
            ))  # fmt: skip
            ref = {s: self._subs[f"{s}{j + 1}_ref"] for s in ("q", "qd")}
            meas = {s: self._subs[f"{s}{j + 1}_meas"] for s in ("q", "qd", "i")}
            self.connect(ref["q"], pos.q_ref)
            self.connect(ref["qd"], pos.qd_ref)
            self.connect(meas["q"], pos.q)
            self.connect(pos.v_ref, spd.v_ref)
            self.connect(ref["qd"], spd.qd_ref)
            self.connect(ff._subs[f"tau_ff{j + 1}"], spd.tau_ff)
            self.connect(meas["qd"], spd.qd)
            self.connect(spd.i_ref, cur.i_ref)
            self.connect(meas["i"], cur.i)
            self.connect(meas["qd"], cur.qd)
            self.connect(cur.u, outs[j])


def scara_cascade_components() -> System:
    """The SCARA cell under the cascade built from components (see the module docstring)."""
    cell = scara_cell()
    model = flatten(ScaraCascadeController(cell), "scara_cascade_components")
    flat = model.discrete
    # the flattened controller takes its own parameter vector: pick it from the cell's
    names = [par.name for par in cell.tab.parameters]
    p = cell.tab.vector
    own = ca.vertcat(*[p[names.index(par.name)] for par in model.parameters])
    z, u = ca.SX.sym("z", len(flat.states)), ca.SX.sym("u", len(flat.inputs))
    ctrl = Discrete.from_sx(
        Ts=flat.Ts,
        states=flat.states,
        inputs=cell.refs + cell.measured,
        outputs=cell.volts,
        z=z,
        u=u,
        p=p,
        z_next=flat.F(z, u, own),
        y=flat.G(z, u, own),
        rates=flat.rates,
    )
    return System(
        "scara_cascade_components",
        parameters=cell.tab.parameters,
        continuous=cell.plant,
        discrete=ctrl,
        description="SCARA pick-and-place under the 10 kHz / 1 kHz / 500 Hz cascade built "
        "from sampled components",
        metadata=cell.metadata("scara_cascade_components", __doc__.split("\n\n")[2].strip()),
    )
