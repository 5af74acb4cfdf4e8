"""Causal signal blocks: Constant, Gain, Sum, Integrator, FirstOrder, Limiter, PI/PID.

Theory and sources: docs/THEORY.md §1.5.

Block signals have no unit by default ('' connects to any unit); pass ``unit=`` where
a block should check it.  The continuous :class:`PID` (and :class:`PI`) is the
textbook parallel form with a filtered derivative, output limits and back-calculation
anti-windup::

    e = r - y_m,  v = k e + x_i + k Nd (e - x_d) + u_ff,  u = clamp(v, u_min, u_max)
    dx_i/dt = k/Ti e + (u - v)/Tt,      (Td/Nd) dx_d/dt = e - x_d

:class:`DiscretePID` (and :class:`DiscretePI`) is the same controller sampled with
period ``Ts`` (backward-difference derivative filter, forward-Euler integral)::

    v_k = k e_k + x_i + D_k + u_ff,  D_k = (Tf D_(k-1) + k Td (e_k - e_(k-1))) / (Tf + Ts)
    u_k = clamp(v_k),  x_i+ = x_i + k Ts/Ti e_k + Ts/Tt (u_k - v_k),  Tf = Td / Nd
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca

from mbd.models.component import Component, der
from mbd.models.connectors import RealInput, RealOutput
from mbd.models.errors import DeclarationError

__all__ = [
    "Constant",
    "DiscretePI",
    "DiscretePID",
    "FirstOrder",
    "Gain",
    "Integrator",
    "Limiter",
    "PI",
    "PID",
    "Sum",
]


class _SISO(Component):
    def __init__(self, *, unit: str = "", **modifiers: Any) -> None:
        self.unit = unit
        super().__init__(**modifiers)

    def build(self) -> None:
        self.u = RealInput(self.unit, "input")
        self.y = RealOutput(self.unit, "output")


class Constant(Component):
    """``y = k`` (a set point, a bias)."""

    def __init__(self, *, unit: str = "", **modifiers: Any) -> None:
        self.unit = unit
        super().__init__(**modifiers)

    def build(self) -> None:
        k = self.parameter("k", 1.0, self.unit, "value")
        self.y = RealOutput(self.unit, "output")
        self.equation(self.y.s == k)


class Gain(Component):
    """``y = k u`` (``unit_in``/``unit_out`` for the connectors)."""

    def __init__(self, *, unit_in: str = "", unit_out: str = "", **modifiers: Any) -> None:
        self.units = (unit_in, unit_out)
        super().__init__(**modifiers)

    def build(self) -> None:
        k = self.parameter("k", 1.0, "", "gain")
        self.u = RealInput(self.units[0], "input")
        self.y = RealOutput(self.units[1], "output")
        self.equation(self.y.s == k * self.u.s)


class Sum(Component):
    """``y = sum(signs[i] * u<i+1>)``, e.g. ``Sum(signs=(1, -1))`` for ``u1 - u2``."""

    def __init__(self, *, signs: Sequence[float] = (1, 1), unit: str = "", **modifiers: Any):
        if not signs:
            raise DeclarationError("Sum: needs at least one input sign")
        self.signs = tuple(float(s) for s in signs)
        self.unit = unit
        super().__init__(**modifiers)

    def build(self) -> None:
        total = ca.SX(0)
        for k, sign in enumerate(self.signs, start=1):
            port = self.add(f"u{k}", RealInput(self.unit, f"input {k}"))
            total += sign * port.s
        self.y = RealOutput(self.unit, "output")
        self.equation(self.y.s == total)


class Integrator(_SISO):
    """``dx/dt = k u``, ``y = x`` (start value: modifier ``x``)."""

    def build(self) -> None:
        super().build()
        k = self.parameter("k", 1.0, "", "integrator gain")
        x = self.variable("x", self.unit, "integral")
        self.equation(der(x) == k * self.u.s)
        self.equation(self.y.s == x)


class FirstOrder(_SISO):
    """``T dx/dt = k u - x``, ``y = x``."""

    def build(self) -> None:
        super().build()
        k = self.parameter("k", 1.0, "", "gain")
        T = self.parameter("T", 1.0, "s", "time constant")
        self.require(T > 0, "a time constant is positive")
        x = self.variable("x", self.unit, "state")
        self.equation(T * der(x) == k * self.u.s - x)
        self.equation(self.y.s == x)


class Limiter(_SISO):
    """``y = min(max(u, y_min), y_max)``."""

    def build(self) -> None:
        super().build()
        y_min = self.parameter("y_min", -1.0, self.unit, "lower limit")
        y_max = self.parameter("y_max", 1.0, self.unit, "upper limit")
        self.require(y_min <= y_max, "the lower limit is not above the upper limit")
        self.equation(self.y.s == ca.fmin(ca.fmax(self.u.s, y_min), y_max))


class _Controller(Component):
    """Reference ``r``, measurement ``y_m``, optional feed-forward ``u_ff`` (default 0),
    actuator command ``u``; the common parameters."""

    derivative = True

    def __init__(self, *, unit_in: str = "", unit_out: str = "", **modifiers: Any) -> None:
        self.units = (unit_in, unit_out)
        super().__init__(**modifiers)

    def build(self) -> None:
        ui, uo = self.units
        self.r = RealInput(ui, "reference")
        self.y_m = RealInput(ui, "measurement")
        self.u_ff = RealInput(uo, "feed-forward, added before the limits", default=0.0)
        self.u = RealOutput(uo, "actuator command")
        self.k = self.parameter("k", 1.0, "", "proportional gain")
        self.Ti = self.parameter("Ti", 1.0, "s", "integral time")
        if self.derivative:
            self.Td = self.parameter("Td", 0.1, "s", "derivative time")
            self.Nd = self.parameter("Nd", 10.0, "1", "derivative filter: Tf = Td / Nd")
        self.Tt = self.parameter("Tt", 0.1, "s", "anti-windup tracking time")
        self.u_min = self.parameter("u_min", -1e9, uo, "lower output limit")
        self.u_max = self.parameter("u_max", 1e9, uo, "upper output limit")
        self.require(self.Ti > 0, "the integral time is positive")
        self.require(self.Tt > 0, "the anti-windup tracking time is positive")
        self.require(self.u_min <= self.u_max, "the lower output limit is not above the upper")
        if self.derivative:
            self.require(self.Td >= 0, "the derivative time is not negative")
            self.require(self.Nd > 0, "the derivative filter ratio is positive")
        self.e = self.variable("e", ui, "control error r - y_m")
        self.v = self.variable("v", uo, "unlimited command")
        self.equation(self.e == self.r.s - self.y_m.s)
        self.equation(self.u.s == ca.fmin(ca.fmax(self.v, self.u_min), self.u_max))


class PID(_Controller):
    """Continuous PID with filtered derivative, output limits and anti-windup (see module)."""

    def build(self) -> None:
        super().build()
        x_i = self.variable("x_i", self.units[1], "integral part")
        self.equation(der(x_i) == self.k / self.Ti * self.e + (self.u.s - self.v) / self.Tt)
        if self.derivative:
            x_d = self.variable("x_d", self.units[0], "filtered error (derivative filter)")
            self.equation(self.Td / self.Nd * der(x_d) == self.e - x_d)
            d = self.k * self.Nd * (self.e - x_d)
            self.equation(self.v == self.k * self.e + x_i + d + self.u_ff.s)
        else:
            self.equation(self.v == self.k * self.e + x_i + self.u_ff.s)


class PI(PID):
    """Continuous PI with output limits and anti-windup."""

    derivative = False


class DiscretePID(_Controller):
    """Sampled PID (period ``Ts``): the discrete counterpart of :class:`PID`."""

    def __init__(self, Ts: float, **kwargs: Any) -> None:
        self.Ts = float(Ts)
        super().__init__(**kwargs)

    def build(self) -> None:
        self.sample(self.Ts)
        super().build()
        Ts = self.Ts
        x_i = self.discrete_state("x_i", self.units[1], "integral part")
        self.update(x_i, x_i + self.k * Ts / self.Ti * self.e + Ts / self.Tt * (self.u.s - self.v))
        if self.derivative:
            e_prev = self.discrete_state("e_prev", self.units[0], "previous error")
            d_prev = self.discrete_state("d_prev", self.units[1], "previous derivative part")
            d = self.variable("d", self.units[1], "derivative part")
            Tf = self.Td / self.Nd
            self.equation(d == (Tf * d_prev + self.k * self.Td * (self.e - e_prev)) / (Tf + Ts))
            self.update(e_prev, self.e)
            self.update(d_prev, d)
            self.equation(self.v == self.k * self.e + x_i + d + self.u_ff.s)
        else:
            self.equation(self.v == self.k * self.e + x_i + self.u_ff.s)


class DiscretePI(DiscretePID):
    """Sampled PI with output limits and anti-windup."""

    derivative = False
