"""1-D rotational mechanics, in the spirit of Modelica.Mechanics.Rotational.

Theory and sources: docs/THEORY.md §1.1.

Sign convention: a flange's ``tau`` is the torque acting *on the component* through
that flange; ``phi`` is the absolute angle.  Relative quantities are
``phi_rel = flange_b.phi - flange_a.phi``.
"""

from __future__ import annotations

import casadi as ca

from mbd.models.component import Component, der
from mbd.models.connectors import RealInput, RealOutput, RotationalFlange
from mbd.models.relations import if_else

__all__ = [
    "AngleSensor",
    "Damper",
    "ElastoBacklash",
    "Fixed",
    "IdealGear",
    "Inertia",
    "Position",
    "Spring",
    "SpringDamper",
    "SpeedSensor",
    "TorqueSensor",
    "TorqueSource",
]


class Fixed(Component):
    """A flange fixed at angle ``phi0`` [rad] (the housing)."""

    def build(self) -> None:
        phi0 = self.parameter("phi0", 0.0, "rad", "fixed angle", tunable=False)
        self.flange = RotationalFlange()
        self.equation(self.flange.phi == phi0)


class Inertia(Component):
    """Rigid rotating body: ``J der(w) = flange_a.tau + flange_b.tau``."""

    def build(self) -> None:
        J = self.parameter("J", 1.0, "kg.m2", "moment of inertia")
        self.require(J > 0, "a moment of inertia is positive")
        self.flange_a = RotationalFlange()
        self.flange_b = RotationalFlange()
        phi = self.variable("phi", "rad", "rotation angle")
        w = self.variable("w", "rad/s", "angular velocity")
        self.equation(phi == self.flange_a.phi)
        self.equation(phi == self.flange_b.phi)
        self.equation(der(phi) == w)
        self.equation(J * der(w) == self.flange_a.tau + self.flange_b.tau)


class _Compliant(Component):
    """Two flanges, relative angle ``phi_rel`` and the transmitted torque ``tau``."""

    def build(self) -> None:
        self.flange_a = RotationalFlange()
        self.flange_b = RotationalFlange()
        self.phi_rel = self.variable("phi_rel", "rad", "relative angle b - a")
        self.tau = self.variable("tau", "N.m", "torque transmitted from a to b")
        self.equation(self.phi_rel == self.flange_b.phi - self.flange_a.phi)
        self.equation(self.flange_b.tau == self.tau)
        self.equation(self.flange_a.tau == -self.tau)


class Spring(_Compliant):
    """Linear torsional spring: ``tau = c (phi_rel - phi_rel0)``."""

    def build(self) -> None:
        super().build()
        c = self.parameter("c", 1e3, "N.m/rad", "stiffness")
        phi_rel0 = self.parameter("phi_rel0", 0.0, "rad", "unstretched relative angle")
        self.equation(self.tau == c * (self.phi_rel - phi_rel0))


class Damper(_Compliant):
    """Linear torsional damper: ``tau = d der(phi_rel)``."""

    def build(self) -> None:
        super().build()
        d = self.parameter("d", 1.0, "N.m.s/rad", "damping")
        self.require(d >= 0, "a passive damper's damping is not negative")
        self.equation(self.tau == d * der(self.flange_b.phi - self.flange_a.phi))


class SpringDamper(_Compliant):
    """Spring and damper in parallel: ``tau = c (phi_rel - phi_rel0) + d der(phi_rel)``."""

    def build(self) -> None:
        super().build()
        c = self.parameter("c", 1e3, "N.m/rad", "stiffness")
        d = self.parameter("d", 1.0, "N.m.s/rad", "damping")
        self.require(c >= 0, "a spring's stiffness is not negative")
        self.require(d >= 0, "a passive damper's damping is not negative")
        phi_rel0 = self.parameter("phi_rel0", 0.0, "rad", "unstretched relative angle")
        w_rel = der(self.flange_b.phi - self.flange_a.phi)
        self.equation(self.tau == c * (self.phi_rel - phi_rel0) + d * w_rel)


class ElastoBacklash(_Compliant):
    """Spring-damper in series with a backlash gap of total width ``b`` (MSL
    ``Rotational.Components.ElastoBacklash``; docs/THEORY.md §8.5).

    With ``phi = phi_rel - phi_rel0``: no torque inside the gap ``|phi| <= b/2``; in
    contact ``tau = c (phi -+ b/2) + d w_rel``, never pulling the sides together (clipped
    at zero, without an event, like MSL's ``noEvent`` there).  The two contact relations
    ``phi > b/2`` and ``phi < -b/2`` are held: contact begins and ends at located events.
    """

    def build(self) -> None:
        super().build()
        b = self.parameter("b", 0.01, "rad", "total backlash (width of the gap)")
        c = self.parameter("c", 1e5, "N.m/rad", "contact stiffness")
        d = self.parameter("d", 0.0, "N.m.s/rad", "contact damping")
        phi_rel0 = self.parameter("phi_rel0", 0.0, "rad", "relative angle at the gap's centre")
        self.require(b >= 0, "a backlash is not negative")
        self.require(c > 0, "a contact stiffness is positive")
        self.require(d >= 0, "a contact damping is not negative")
        phi = self.phi_rel - phi_rel0
        w_rel = der(self.flange_b.phi - self.flange_a.phi)
        pushing = ca.fmax(c * (phi - b / 2) + d * w_rel, 0)
        pulling = ca.fmin(c * (phi + b / 2) + d * w_rel, 0)
        self.equation(self.tau == if_else(phi > b / 2, pushing, if_else(phi < -b / 2, pulling, 0)))


class IdealGear(Component):
    """Ideal gear without inertia: ``phi_a = ratio phi_b``, ``0 = ratio tau_a + tau_b``."""

    def build(self) -> None:
        ratio = self.parameter("ratio", 1.0, "1", "transmission ratio phi_a / phi_b")
        self.require(ratio != 0, "a transmission ratio is not zero")
        self.flange_a = RotationalFlange()
        self.flange_b = RotationalFlange()
        self.equation(self.flange_a.phi == ratio * self.flange_b.phi)
        self.equation(ratio * self.flange_a.tau + self.flange_b.tau == 0)


class TorqueSource(Component):
    """Drives ``flange`` with the torque of input ``tau`` (reaction on the housing)."""

    def build(self) -> None:
        self.tau = RealInput("N.m", "driving torque")
        self.flange = RotationalFlange()
        self.equation(self.flange.tau == -self.tau.s)


class Position(Component):
    """Moves ``flange`` to follow the input angle ``phi_ref`` through a filter.

    A prescribed angle would need its derivatives (index reduction differentiates the
    constraint twice), so, as Modelica's ``Position(exact=false)``, the reference passes a
    critically damped second-order filter of bandwidth ``f_crit`` [Hz] whose angle and
    speed are states: ``der(phi) = w``, ``der(w) = w_c^2 (phi_ref - phi) - 2 w_c w``,
    ``w_c = 2 pi f_crit``.  The flange torque is whatever the motion takes.
    """

    def build(self) -> None:
        f_crit = self.parameter("f_crit", 50.0, "Hz", "filter bandwidth")
        self.require(f_crit > 0, "a filter bandwidth is positive")
        self.phi_ref = RealInput("rad", "reference angle")
        self.flange = RotationalFlange()
        phi = self.variable("phi", "rad", "filtered angle")
        w = self.variable("w", "rad/s", "filtered speed")
        wc = 2 * ca.pi * f_crit
        self.equation(phi == self.flange.phi)
        self.equation(der(phi) == w)
        self.equation(der(w) == wc * wc * (self.phi_ref.s - phi) - 2 * wc * w)


class AngleSensor(Component):
    """Measures the absolute angle of ``flange`` (output ``phi``, no reaction)."""

    def build(self) -> None:
        self.flange = RotationalFlange()
        self.phi = RealOutput("rad", "measured angle")
        self.equation(self.phi.s == self.flange.phi)
        self.equation(self.flange.tau == 0)


class SpeedSensor(Component):
    """Measures the angular velocity of ``flange`` (output ``w``, no reaction)."""

    def build(self) -> None:
        self.flange = RotationalFlange()
        self.w = RealOutput("rad/s", "measured angular velocity")
        self.equation(self.w.s == der(self.flange.phi))
        self.equation(self.flange.tau == 0)


class TorqueSensor(Component):
    """Measures the torque passed from ``flange_a`` to ``flange_b`` (rigid, massless)."""

    def build(self) -> None:
        self.flange_a = RotationalFlange()
        self.flange_b = RotationalFlange()
        self.tau = RealOutput("N.m", "measured torque")
        self.equation(self.flange_a.phi == self.flange_b.phi)
        self.equation(self.flange_a.tau + self.flange_b.tau == 0)
        self.equation(self.tau.s == self.flange_a.tau)
