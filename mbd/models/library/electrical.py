"""Analog electrical components and the electromechanical EMF, as in Modelica.Electrical.

Theory and sources: docs/THEORY.md §1.1, §1.6.

A pin's current ``i`` flows *into* the component; a two-pin element has
``v = p.v - n.v`` and ``i = p.i = -n.i``.  :class:`DCMotor` assembles armature
resistance and inductance, the EMF and the rotor inertia with viscous bearing friction.
"""

from __future__ import annotations

from mbd.models.component import Component, der
from mbd.models.connectors import Pin, RealInput, RealOutput, RotationalFlange
from mbd.models.library.rotational import Damper, Fixed, Inertia

__all__ = [
    "Capacitor",
    "ConstantVoltage",
    "CurrentSensor",
    "DCMotor",
    "EMF",
    "Ground",
    "Inductor",
    "Resistor",
    "VoltageSensor",
    "VoltageSource",
]


class Ground(Component):
    """Zero potential reference: ``p.v = 0``."""

    def build(self) -> None:
        self.p = Pin()
        self.equation(self.p.v == 0)


class _OnePort(Component):
    def build(self) -> None:
        self.p = Pin()
        self.n = Pin()
        self.v = self.variable("v", "V", "voltage drop p - n")
        self.i = self.variable("i", "A", "current from p to n")
        self.equation(self.v == self.p.v - self.n.v)
        self.equation(self.p.i + self.n.i == 0)
        self.equation(self.i == self.p.i)


class Resistor(_OnePort):
    """Ohm's law ``v = R i``."""

    def build(self) -> None:
        super().build()
        R = self.parameter("R", 1.0, "Ohm", "resistance")
        self.require(R >= 0, "a resistance is not negative")
        self.equation(self.v == R * self.i)


class Inductor(_OnePort):
    """``L der(i) = v``."""

    def build(self) -> None:
        super().build()
        L = self.parameter("L", 1e-3, "H", "inductance")
        self.require(L > 0, "an inductance is positive")
        self.equation(L * der(self.i) == self.v)


class Capacitor(_OnePort):
    """``C der(v) = i``."""

    def build(self) -> None:
        super().build()
        C = self.parameter("C", 1e-6, "F", "capacitance")
        self.require(C > 0, "a capacitance is positive")
        self.equation(C * der(self.v) == self.i)


class VoltageSource(_OnePort):
    """Ideal voltage source driven by the input ``u``: ``v = u``."""

    def build(self) -> None:
        super().build()
        self.u = RealInput("V", "source voltage")
        self.equation(self.v == self.u.s)


class ConstantVoltage(_OnePort):
    """Ideal constant voltage source ``v = V``."""

    def build(self) -> None:
        super().build()
        V = self.parameter("V", 1.0, "V", "source voltage")
        self.equation(self.v == V)


class CurrentSensor(_OnePort):
    """Ideal ammeter (zero voltage drop); output ``i_meas``."""

    def build(self) -> None:
        super().build()
        self.i_meas = RealOutput("A", "measured current")
        self.equation(self.v == 0)
        self.equation(self.i_meas.s == self.i)


class VoltageSensor(Component):
    """Ideal voltmeter (no current); output ``v_meas = p.v - n.v``."""

    def build(self) -> None:
        self.p = Pin()
        self.n = Pin()
        self.v_meas = RealOutput("V", "measured voltage")
        self.equation(self.p.i == 0)
        self.equation(self.n.i == 0)
        self.equation(self.v_meas.s == self.p.v - self.n.v)


class EMF(Component):
    """Ideal electromechanical converter: ``v = k w``, ``flange.tau = -k i``."""

    def build(self) -> None:
        k = self.parameter("k", 0.1, "N.m/A", "torque (and back-EMF) constant")
        self.p = Pin()
        self.n = Pin()
        self.flange = RotationalFlange()
        self.v = self.variable("v", "V", "back-EMF")
        self.i = self.variable("i", "A", "armature current")
        self.equation(self.v == self.p.v - self.n.v)
        self.equation(self.p.i + self.n.i == 0)
        self.equation(self.i == self.p.i)
        self.equation(self.v == k * der(self.flange.phi))
        self.equation(self.flange.tau == -k * self.i)


class DCMotor(Component):
    """Permanent-magnet DC motor: armature ``R``, ``L``, EMF ``k``, rotor ``J``, bearing ``b``.

    Pins ``p``/``n`` are the armature terminals, ``flange`` the shaft.  Electrical:
    ``L di/dt = v - R i - k w``; mechanical: ``J dw/dt = k i - b w + flange.tau``.
    """

    def build(self) -> None:
        R = self.parameter("R", 1.0, "Ohm", "armature resistance")
        L = self.parameter("L", 1e-3, "H", "armature inductance")
        k = self.parameter("k", 0.05, "N.m/A", "torque constant")
        J = self.parameter("J", 1e-5, "kg.m2", "rotor inertia")
        b = self.parameter("b", 1e-6, "N.m.s/rad", "viscous bearing friction")
        self.require(k != 0, "the torque constant is not zero")
        self.p = Pin()
        self.n = Pin()
        self.flange = RotationalFlange()
        self.resistor = Resistor(R=R)
        self.inductor = Inductor(L=L)
        self.emf = EMF(k=k)
        self.rotor = Inertia(J=J)
        self.bearing = Damper(d=b)
        self.housing = Fixed()
        self.connect(self.p, self.resistor.p)
        self.connect(self.resistor.n, self.inductor.p)
        self.connect(self.inductor.n, self.emf.p)
        self.connect(self.emf.n, self.n)
        self.connect(self.emf.flange, self.rotor.flange_a)
        self.connect(self.housing.flange, self.bearing.flange_a)
        self.connect(self.bearing.flange_b, self.rotor.flange_a)
        self.connect(self.rotor.flange_b, self.flange)
