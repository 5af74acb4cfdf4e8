"""The servo cascade's loops as sampled components, each at its own rate.

Theory and sources: docs/THEORY.md §7 and §1.8.  Each component samples with its own
period (``sample(Ts, offset=..., group=...)``) and states its loop with the laws of
:mod:`~mbd.models.robots.servo` (so a cascade built from them computes what the
equations-of-motion form computes, operation for operation); connected, a model of
several rates flattens into a multi-rate discrete partition
(:mod:`mbd.models.rate_groups`).  Parameters are declared under the names the laws use
(``K_pi``, ``N``, ...); a cell binds them to its own with modifiers.

- :class:`CurrentLoop`: ``u = sat(K_pi (i_ref - i) + I_i + k_e N q', u_max)``, the
  integrator ``I_i`` by forward Euler over the loop's period, with anti-windup;
- :class:`SpeedLoop`: the velocity I-P loop, ``i_ref = sat((tau_ff + K_pv (q'_ref -
  q') + I_v) / (N k_t), i_max)``, integrator ``I_v``;
- :class:`PositionLoop`: ``v_ref = q'_ref + K_pp (q_ref - q)``;
- :class:`SampledLaw`: outputs given as expressions of its inputs and parameters (a
  feed-forward computed from a model), sampled at its own rate.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import casadi as ca

from mbd.models.component import Component
from mbd.models.connectors import RealInput, RealOutput
from mbd.models.robots.servo import current_law, position_law, velocity_law

__all__ = ["CurrentLoop", "PositionLoop", "SampledLaw", "SpeedLoop"]


class _Loop(Component):
    """A loop sampled every ``Ts`` seconds from ``offset``, in rate group ``group``;
    ``unit`` is the joint's (``rad``, ``m``), speeds are in ``unit/s``."""

    #: (name, unit, description) of the parameters the loop's law reads.
    PARAMETERS: tuple[tuple[str, str, str], ...] = ()

    def __init__(
        self,
        Ts: float,
        *,
        offset: float = 0.0,
        group: str | None = None,
        unit: str = "rad",
        **modifiers: Any,
    ) -> None:
        self.schedule = (float(Ts), float(offset), group)
        self.unit, self.speed = unit, f"{unit}/s"
        super().__init__(**modifiers)

    def build(self) -> None:
        Ts, offset, group = self.schedule
        self.sample(Ts, offset=offset, group=group)
        self.par = {
            name: self.parameter(name, 1.0, unit, text) for name, unit, text in self.PARAMETERS
        }


class CurrentLoop(_Loop):
    """The current PI: inputs ``i_ref``, ``i``, ``qd``; output ``u`` [V]; state ``I_i``."""

    PARAMETERS = (
        ("K_pi", "V/A", "current-loop proportional gain"),
        ("K_ii", "V/(A.s)", "current-loop integral gain"),
        ("k_e", "V.s/rad", "motor back-EMF constant"),
        ("N", "1", "gear ratio"),
        ("u_max", "V", "supply voltage"),
    )

    def __init__(self, Ts: float, *, I_start: float = 0.0, **kwargs: Any) -> None:
        self.I_start = float(I_start)
        super().__init__(Ts, **kwargs)

    def build(self) -> None:
        super().build()
        self.i_ref = RealInput("A", "current reference")
        self.i = RealInput("A", "measured current")
        self.qd = RealInput(self.speed, "measured joint speed")
        self.u = RealOutput("V", "motor voltage")
        I_i = self.discrete_state("I_i", "V", "current-loop integrator", start=self.I_start)
        u, rate = current_law(
            i_ref=self.i_ref.s, i=self.i.s, qd=self.qd.s, I_i=I_i, gains=self.par, drive=self.par
        )
        self.equation(self.u.s == u)
        self.update(I_i, I_i + self.schedule[0] * rate)


class SpeedLoop(_Loop):
    """The velocity I-P loop: inputs ``v_ref``, ``qd_ref``, ``tau_ff``, ``qd``; output
    ``i_ref`` [A] (start ``i_start``); state ``I_v``."""

    PARAMETERS = (
        ("K_pv", "N.m.s/rad", "velocity-loop proportional gain"),
        ("K_iv", "N.m/rad", "velocity-loop integral gain"),
        ("N", "1", "gear ratio"),
        ("k_t", "N.m/A", "motor torque constant"),
        ("i_max", "A", "peak current"),
    )

    def __init__(self, Ts: float, *, i_start: float = 0.0, effort: str = "N.m",
                 **kwargs: Any) -> None:  # fmt: skip
        self.i_start, self.effort = float(i_start), effort
        super().__init__(Ts, **kwargs)

    def build(self) -> None:
        super().build()
        self.v_ref = RealInput(self.speed, "speed reference")
        self.qd_ref = RealInput(self.speed, "speed reference of the plan")
        self.tau_ff = RealInput(self.effort, "feed-forward torque")
        self.qd = RealInput(self.speed, "measured joint speed")
        self.i_ref = RealOutput("A", "current reference", start=self.i_start)
        I_v = self.discrete_state("I_v", self.effort, "velocity-loop integrator")
        i_ref, rate, _ = velocity_law(
            v_ref=self.v_ref.s, qd_ref=self.qd_ref.s, tau_ff=self.tau_ff.s, qd=self.qd.s,
            I_v=I_v, gains=self.par, drive=self.par,
        )  # fmt: skip
        self.equation(self.i_ref.s == i_ref)
        self.update(I_v, I_v + self.schedule[0] * rate)


class PositionLoop(_Loop):
    """The position P loop: inputs ``q_ref``, ``qd_ref``, ``q``; output ``v_ref``."""

    PARAMETERS = (("K_pp", "1/s", "position-loop gain"),)

    def build(self) -> None:
        super().build()
        self.q_ref = RealInput(self.unit, "position reference")
        self.qd_ref = RealInput(self.speed, "speed reference of the plan")
        self.q = RealInput(self.unit, "measured joint position")
        self.v_ref = RealOutput(self.speed, "speed reference")
        v_ref = position_law(
            q_ref=self.q_ref.s, qd_ref=self.qd_ref.s, q=self.q.s, I_p=None, gains=self.par
        )
        self.equation(self.v_ref.s == v_ref)


class SampledLaw(Component):
    """Outputs that are expressions of inputs and parameters, sampled every ``Ts``.

    ``inputs`` and ``outputs`` are ``(name, unit, start)`` rows; ``law`` maps the input
    symbols (in order) and ``parameters`` (``{name: (value, unit, symbol)}``: the law's
    own symbols, each declared here as a parameter and substituted) to one expression
    per output.
    """

    def __init__(
        self,
        Ts: float,
        *,
        inputs: Sequence[tuple[str, str, float]],
        outputs: Sequence[tuple[str, str, float]],
        law: Any,
        parameters: Mapping[str, tuple[float, str, ca.SX]],
        offset: float = 0.0,
        group: str | None = None,
        **modifiers: Any,
    ) -> None:
        self.spec = (float(Ts), float(offset), group, tuple(inputs), tuple(outputs), law)
        self.law_parameters = dict(parameters)
        super().__init__(**modifiers)

    def build(self) -> None:
        Ts, offset, group, inputs, outputs, law = self.spec
        self.sample(Ts, offset=offset, group=group)
        ins = [self.add(n, RealInput(unit, start=start)) for n, unit, start in inputs]
        outs = [self.add(n, RealOutput(unit, start=start)) for n, unit, start in outputs]
        own = [self.parameter(n, v, unit) for n, (v, unit, _) in self.law_parameters.items()]
        theirs = [sym for _, _, sym in self.law_parameters.values()]
        exprs = ca.substitute(list(law([c.s for c in ins])), theirs, own)
        for c, e in zip(outs, exprs):
            self.equation(c.s == e)
