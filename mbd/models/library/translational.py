"""1-D translational mechanics, in the spirit of Modelica.Mechanics.Translational.

Theory and sources: docs/THEORY.md §1.1.

A flange's ``f`` is the force acting *on the component* through that flange; ``s`` is
the absolute position; ``s_rel = flange_b.s - flange_a.s``.
"""

from __future__ import annotations

import casadi as ca

from mbd.models.component import Component, der
from mbd.models.connectors import RealInput, RealOutput, TranslationalFlange

__all__ = [
    "ConstantSpeed",
    "Damper",
    "Fixed",
    "ForceSensor",
    "ForceSource",
    "Mass",
    "Position",
    "PositionSensor",
    "SpeedSensor",
    "Spring",
    "SpringDamper",
]


class Fixed(Component):
    """A flange fixed at position ``s0`` [m]."""

    def build(self) -> None:
        s0 = self.parameter("s0", 0.0, "m", "fixed position", tunable=False)
        self.flange = TranslationalFlange()
        self.equation(self.flange.s == s0)


class Mass(Component):
    """Sliding mass: ``m der(v) = flange_a.f + flange_b.f``."""

    def build(self) -> None:
        m = self.parameter("m", 1.0, "kg", "mass")
        self.require(m > 0, "a mass is positive")
        self.flange_a = TranslationalFlange()
        self.flange_b = TranslationalFlange()
        s = self.variable("s", "m", "position")
        v = self.variable("v", "m/s", "velocity")
        self.equation(s == self.flange_a.s)
        self.equation(s == self.flange_b.s)
        self.equation(der(s) == v)
        self.equation(m * der(v) == self.flange_a.f + self.flange_b.f)


class _Compliant(Component):
    def build(self) -> None:
        self.flange_a = TranslationalFlange()
        self.flange_b = TranslationalFlange()
        self.s_rel = self.variable("s_rel", "m", "relative position b - a")
        self.f = self.variable("f", "N", "force transmitted from a to b")
        self.equation(self.s_rel == self.flange_b.s - self.flange_a.s)
        self.equation(self.flange_b.f == self.f)
        self.equation(self.flange_a.f == -self.f)


class Spring(_Compliant):
    """Linear spring: ``f = c (s_rel - s_rel0)``."""

    def build(self) -> None:
        super().build()
        c = self.parameter("c", 1e3, "N/m", "stiffness")
        s_rel0 = self.parameter("s_rel0", 0.0, "m", "unstretched length")
        self.equation(self.f == c * (self.s_rel - s_rel0))


class Damper(_Compliant):
    """Linear damper: ``f = d der(s_rel)``."""

    def build(self) -> None:
        super().build()
        d = self.parameter("d", 1.0, "N.s/m", "damping")
        self.require(d >= 0, "a passive damper's damping is not negative")
        self.equation(self.f == d * der(self.flange_b.s - self.flange_a.s))


class SpringDamper(_Compliant):
    """Spring and damper in parallel."""

    def build(self) -> None:
        super().build()
        c = self.parameter("c", 1e3, "N/m", "stiffness")
        d = self.parameter("d", 1.0, "N.s/m", "damping")
        self.require(c >= 0, "a spring's stiffness is not negative")
        self.require(d >= 0, "a passive damper's damping is not negative")
        s_rel0 = self.parameter("s_rel0", 0.0, "m", "unstretched length")
        v_rel = der(self.flange_b.s - self.flange_a.s)
        self.equation(self.f == c * (self.s_rel - s_rel0) + d * v_rel)


class ForceSource(Component):
    """Drives ``flange`` with the force of input ``f`` (reaction on the ground)."""

    def build(self) -> None:
        self.f = RealInput("N", "driving force")
        self.flange = TranslationalFlange()
        self.equation(self.flange.f == -self.f.s)


class ConstantSpeed(Component):
    """Moves ``flange`` at the constant speed ``v_fixed`` (a belt, a conveyor)."""

    def build(self) -> None:
        v_fixed = self.parameter("v_fixed", 1.0, "m/s", "prescribed speed")
        self.flange = TranslationalFlange()
        s = self.variable("s", "m", "position", fixed=True)
        self.equation(s == self.flange.s)
        self.equation(der(s) == v_fixed)


class Position(Component):
    """Moves ``flange`` to follow the input ``s_ref`` through a critically damped filter.

    The translational twin of :class:`mbd.models.library.rotational.Position`:
    ``der(s) = v``, ``der(v) = w_c^2 (s_ref - s) - 2 w_c v``, ``w_c = 2 pi f_crit``.
    """

    def build(self) -> None:
        f_crit = self.parameter("f_crit", 50.0, "Hz", "filter bandwidth")
        self.require(f_crit > 0, "a filter bandwidth is positive")
        self.s_ref = RealInput("m", "reference position")
        self.flange = TranslationalFlange()
        s = self.variable("s", "m", "filtered position")
        v = self.variable("v", "m/s", "filtered velocity")
        wc = 2 * ca.pi * f_crit
        self.equation(s == self.flange.s)
        self.equation(der(s) == v)
        self.equation(der(v) == wc * wc * (self.s_ref.s - s) - 2 * wc * v)


class PositionSensor(Component):
    """Measures the absolute position of ``flange`` (output ``s``)."""

    def build(self) -> None:
        self.flange = TranslationalFlange()
        self.s = RealOutput("m", "measured position")
        self.equation(self.s.s == self.flange.s)
        self.equation(self.flange.f == 0)


class SpeedSensor(Component):
    """Measures the velocity of ``flange`` (output ``v``)."""

    def build(self) -> None:
        self.flange = TranslationalFlange()
        self.v = RealOutput("m/s", "measured velocity")
        self.equation(self.v.s == der(self.flange.s))
        self.equation(self.flange.f == 0)


class ForceSensor(Component):
    """Measures the force passed from ``flange_a`` to ``flange_b`` (rigid, massless)."""

    def build(self) -> None:
        self.flange_a = TranslationalFlange()
        self.flange_b = TranslationalFlange()
        self.f = RealOutput("N", "measured force")
        self.equation(self.flange_a.s == self.flange_b.s)
        self.equation(self.flange_a.f + self.flange_b.f == 0)
        self.equation(self.f.s == self.flange_a.f)
