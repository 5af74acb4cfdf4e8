"""Friction: static (Coulomb, viscous, Stribeck) and dynamic (Dahl, LuGre) models.

Every element sits between two flanges and acts on their relative velocity
``v = der(flange_b.x - flange_a.x)``; ``flange_b`` receives the friction force ``f``
(opposing ``v``) and ``flange_a`` the reaction.  Each comes in a translational version
(force [N], velocity [m/s]) and a rotational one (``Rotational...``: torque [N.m],
angular velocity [rad/s]); the parameter names are the same.

Static curve (docs/THEORY.md §8.1; the Stribeck curve of H. Olsson, K. J. Astrom,
C. Canudas de Wit, M. Gafvert, P. Lischinsky, "Friction models and friction
compensation", European Journal of Control 4(3), 1998, Sec. 2), for each sign of ``v``::

    F(v) = sgn(v) (F_C + (F_S - F_C) exp(-|v / v_S|^delta)) + F_v v

with direction-dependent parameters (``F_C``/``F_C_neg`` etc.) when
``symmetric=False``.

Regularisation
--------------
``sgn(v)`` is discontinuous at rest.  ``mode="smooth"`` (default) replaces it by
``tanh(v / v_reg)``: the curve is exact to within ``1 - tanh(|v| / v_reg)`` (below
``1e-8`` for ``|v| > 10 v_reg``), continuous, and an ODE solver can step through zero
velocity; the price is a creep of order ``v_reg`` where true friction would stick.
``mode="exact"`` keeps ``sgn`` (the static curve itself, for evaluation and for
sliding that never reverses).

Stick-slip
----------
Static curves cannot stick.  ``StribeckFriction(mode="stick-slip")`` keeps the same
parameters (direction-dependent too) and adds the LuGre bristle state ``z``
(``sigma0``, ``sigma1``)::

    dz/dt = v - sigma0 |v| z / g(v),   g(v) = F_C + (F_S - F_C) exp(-|v/v_S|^delta)
    f = sigma0 z + sigma1 dz/dt + F_v v

so it sticks (elastic pre-sliding below the break-away force ``F_S``) and, in steady
sliding, gives exactly the Stribeck curve above.  :class:`LuGreFriction` is that model
with its usual default parameters, and :class:`DahlFriction` the simpler pre-sliding
model (hysteresis, no Stribeck effect).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from mbd.models.component import Component, der
from mbd.models.connectors import RotationalFlange, TranslationalFlange
from mbd.models.errors import DeclarationError
from mbd.models.relations import if_else, pre

__all__ = [
    "CoulombFriction",
    "DahlFriction",
    "LuGreFriction",
    "RotationalCoulombFriction",
    "RotationalDahlFriction",
    "RotationalLuGreFriction",
    "RotationalStiction",
    "RotationalStribeckFriction",
    "RotationalViscousFriction",
    "Stiction",
    "StribeckFriction",
    "ViscousFriction",
    "stribeck",
    "stribeck_level",
]


def _symbolic(*args: Any) -> bool:
    return any(isinstance(a, (ca.SX, ca.MX)) for a in args)


def _level(exp: Any, fabs: Any, v: Any, F_C: Any, F_S: Any, v_S: Any, delta: Any) -> Any:
    return F_C + (F_S - F_C) * exp(-(fabs(v / v_S) ** delta))


def stribeck_level(v: Any, F_C: Any, F_S: Any, v_S: Any, delta: Any) -> Any:
    """The sliding level ``g(v) = F_C + (F_S - F_C) exp(-|v/v_S|^delta)`` of the curve.

    :func:`stribeck` without its sign and viscous term; also the steady bristle force of
    the LuGre model.  Numbers, NumPy arrays and CasADi expressions, as :func:`stribeck`.
    """
    if _symbolic(v, F_C, F_S, v_S, delta):
        return _level(ca.exp, ca.fabs, v, F_C, F_S, v_S, delta)
    return _level(np.exp, np.abs, np.asarray(v, dtype=float), F_C, F_S, v_S, delta)


def stribeck(
    v: Any,
    F_C: Any,
    F_S: Any,
    v_S: Any,
    delta: Any,
    F_v: Any,
    *,
    sign: Any = None,
) -> Any:
    """The Stribeck curve ``sgn(v) (F_C + (F_S - F_C) exp(-|v/v_S|^delta)) + F_v v``.

    Works on numbers, NumPy arrays and CasADi expressions; ``sign`` overrides
    ``sgn(v)`` (for example by a smooth ``tanh(v / v_reg)``).  The one implementation
    of the curve: the components below and the servo drives of
    :mod:`mbd.models.robots.servo` use it.
    """
    if _symbolic(v, F_C, F_S, v_S, delta, F_v, sign):
        s = ca.sign(v) if sign is None else sign
        return s * _level(ca.exp, ca.fabs, v, F_C, F_S, v_S, delta) + F_v * v
    v = np.asarray(v, dtype=float)
    s = np.sign(v) if sign is None else sign
    return s * _level(np.exp, np.abs, v, F_C, F_S, v_S, delta) + F_v * v


class _Friction(Component):
    """Two flanges, the relative velocity ``v`` and the friction force ``F``."""

    rotational = False
    _MODES = ("smooth", "exact")

    def __init__(self, *, mode: str | None = None, **modifiers: Any) -> None:
        mode = mode or self._MODES[0]
        if mode not in self._MODES:
            raise DeclarationError(
                f"{type(self).__name__}: mode must be one of {self._MODES}, got {mode!r}"
            )
        self.mode = mode
        super().__init__(**modifiers)

    def build(self) -> None:
        flange = RotationalFlange if self.rotational else TranslationalFlange
        x, f = ("phi", "tau") if self.rotational else ("s", "f")
        self.vu, self.fu = ("rad/s", "N.m") if self.rotational else ("m/s", "N")
        self.flange_a = flange()
        self.flange_b = flange()
        self.v = self.variable("v", self.vu, "relative velocity b - a")
        self.f = self.variable("f", self.fu, "friction force (torque) on flange_b")
        self.equation(self.v == der(getattr(self.flange_b, x) - getattr(self.flange_a, x)))
        self.equation(getattr(self.flange_b, f) == self.f)
        self.equation(getattr(self.flange_a, f) == -self.f)

    def _bristles(self, g: Any, F_v: Any) -> None:
        """The LuGre bristle state ``z`` with static level ``g(v)`` (see module docs)."""
        xu = self.vu[:-2]
        sigma0 = self.parameter("sigma0", 1e5, f"{self.fu}/{xu}", "bristle stiffness")
        sigma1 = self.parameter("sigma1", 316.0, f"{self.fu}.s/{xu}", "bristle damping")
        self.require(sigma0 > 0, "the bristle stiffness is positive")
        self.require(sigma1 >= 0, "the bristle damping is not negative")
        z = self.variable("z", xu, "mean bristle deflection")
        self.equation(der(z) == self.v - sigma0 * ca.fabs(self.v) * z / g)
        self.equation(self.f == sigma0 * z + sigma1 * der(z) + F_v * self.v)

    def _stribeck_requirements(self, F_C: Any, F_S: Any, v_S: Any, delta: Any, F_v: Any) -> None:
        self.require(F_C >= 0, "a Coulomb friction level is not negative")
        self.require(F_S >= 0, "a static friction level is not negative")
        self.require(v_S > 0, "the Stribeck velocity is positive")
        self.require(delta > 0, "the Stribeck exponent is positive")
        self.require(F_v >= 0, "a viscous friction coefficient is not negative")

    def _sign(self) -> Any:
        if self.mode == "exact":
            return ca.sign(self.v)
        v_reg = self.parameter("v_reg", 1e-4, self.vu, "regularisation velocity")
        self.require(v_reg > 0, "the regularisation velocity is positive")
        return ca.tanh(self.v / v_reg)


class ViscousFriction(_Friction):
    """``F = F_v v``."""

    def build(self) -> None:
        super().build()
        F_v = self.parameter("F_v", 1.0, f"{self.fu}.s/{self.vu[:-2]}", "viscous coefficient")
        self.require(F_v >= 0, "a viscous friction coefficient is not negative")
        self.equation(self.f == F_v * self.v)


class CoulombFriction(_Friction):
    """``F = F_C sgn(v)`` (regularised by ``mode``)."""

    def build(self) -> None:
        super().build()
        F_C = self.parameter("F_C", 1.0, self.fu, "Coulomb friction")
        self.require(F_C >= 0, "a Coulomb friction level is not negative")
        self.equation(self.f == F_C * self._sign())


class StribeckFriction(_Friction):
    """The Stribeck curve (docs/THEORY.md §8.1), optionally with direction-dependent parameters.

    ``mode``: ``"smooth"`` (tanh-regularised), ``"exact"`` (sgn) or ``"stick-slip"``
    (LuGre bristles whose steady sliding force is this curve).
    """

    _MODES = ("smooth", "exact", "stick-slip")

    def __init__(self, *, symmetric: bool = True, mode: str | None = None, **modifiers: Any):
        self.symmetric = symmetric
        super().__init__(mode=mode, **modifiers)

    def build(self) -> None:
        super().build()
        fu, vu = self.fu, self.vu

        def params(suffix: str, label: str) -> list[Any]:
            out = [
                self.parameter(f"F_C{suffix}", 1.0, fu, f"Coulomb friction{label}"),
                self.parameter(f"F_S{suffix}", 1.5, fu, f"static friction{label}"),
                self.parameter(f"v_S{suffix}", 0.01, vu, f"Stribeck velocity{label}"),
                self.parameter(f"delta{suffix}", 2.0, "1", f"Stribeck exponent{label}"),
                self.parameter(f"F_v{suffix}", 0.1, f"{fu}.s/{vu[:-2]}", f"viscous{label}"),
            ]
            self._stribeck_requirements(*out)
            return out

        pos = params("", "" if self.symmetric else " (v > 0)")
        if self.symmetric:
            chosen = pos
        else:
            neg = params("_neg", " (v < 0)")
            chosen = [ca.if_else(self.v >= 0, p, n) for p, n in zip(pos, neg)]
        if self.mode == "stick-slip":
            F_C, F_S, v_S, delta, F_v = chosen
            self._bristles(stribeck_level(self.v, F_C, F_S, v_S, delta), F_v)
        else:
            self.equation(self.f == stribeck(self.v, *chosen, sign=self._sign()))


class DahlFriction(_Friction):
    """Dahl's model: ``dF/dt = sigma0 (v - |v| F / F_C)``: pre-sliding elasticity.

    Under small motions the force grows elastically (stiffness ``sigma0``); it
    saturates at ``F_C`` in sliding; reversals trace a hysteresis loop.
    """

    _MODES = ("dynamic",)

    def build(self) -> None:
        super().build()
        xu = self.vu[:-2]
        F_C = self.parameter("F_C", 1.0, self.fu, "Coulomb friction")
        sigma0 = self.parameter("sigma0", 1e4, f"{self.fu}/{xu}", "rest stiffness")
        self.require(F_C > 0, "the Coulomb friction level is positive (it divides)")
        self.require(sigma0 > 0, "the rest stiffness is positive")
        self.equation(der(self.f) == sigma0 * (self.v - ca.fabs(self.v) * self.f / F_C))


class LuGreFriction(_Friction):
    """LuGre (Canudas de Wit et al. 1995): bristle deflection ``z``, stick-slip capable.

    ``dz/dt = v - sigma0 |v| z / g(v)``, ``g(v) = F_C + (F_S - F_C) exp(-|v/v_S|^delta)``,
    ``f = sigma0 z + sigma1 dz/dt + F_v v``: :class:`StribeckFriction` in
    ``mode="stick-slip"`` (symmetric) with the classic defaults of the LuGre paper.
    """

    _MODES = ("stick-slip",)

    def build(self) -> None:
        super().build()
        fu, vu = self.fu, self.vu
        xu = vu[:-2]
        F_C = self.parameter("F_C", 1.0, fu, "Coulomb friction")
        F_S = self.parameter("F_S", 1.5, fu, "static (break-away) friction")
        v_S = self.parameter("v_S", 1e-3, vu, "Stribeck velocity")
        delta = self.parameter("delta", 2.0, "1", "Stribeck exponent")
        F_v = self.parameter("F_v", 0.4, f"{fu}.s/{xu}", "viscous friction")
        self._stribeck_requirements(F_C, F_S, v_S, delta, F_v)
        self._bristles(stribeck_level(self.v, F_C, F_S, v_S, delta), F_v)


class Stiction(_Friction):
    """Coulomb and viscous friction that sticks: the modes of the MSL ``BearingFriction``
    (docs/THEORY.md §8.4; Otter, Elmqvist and Mattsson, CACSD 1999).

    ``mode``: ``+1`` sliding forward, ``0`` stuck, ``-1`` sliding backward, and ``+2``,
    ``-2`` starting to slide (MSL's ``startForward``/``startBackward``: the force is that
    of sliding while the relative velocity, a rounding error at the breakaway, passes
    zero).  Sliding, ``f = +-F_C + F_v v``; stuck, the relative acceleration is zero and
    ``f`` is whatever that takes.  The unknown ``sa`` is that force while stuck and the
    relative acceleration otherwise (MSL's curve parameter), so every mode has as many
    equations as unknowns; the flattener solves the loop through ``sa`` for each mode.

    Events (held relations): a slide ends where ``v`` crosses zero against it, the element
    is then stuck and tested; a stuck element starts to slide where ``|f|`` rises past
    ``F_S``, in the direction of ``f``; a start becomes a slide where ``v`` passes zero
    (and falls back to stuck if its acceleration reverses first).  ``mode`` starts at
    ``0``; start it at ``+-1`` (a modifier) where the flanges start sliding.
    """

    _MODES = ("modes",)

    def build(self) -> None:
        super().build()
        fu, vu = self.fu, self.vu
        F_C = self.parameter("F_C", 1.0, fu, "Coulomb friction (sliding)")
        F_S = self.parameter("F_S", 1.5, fu, "static friction limit (break-away)")
        F_v = self.parameter("F_v", 0.0, f"{fu}.s/{vu[:-2]}", "viscous friction")
        self.require(F_C >= 0, "the Coulomb friction level is not negative")
        self.require(F_S >= F_C, "the static limit is at least the Coulomb level")
        self.require(F_v >= 0, "a viscous friction coefficient is not negative")
        mode = self.mode_variable(
            "stick_mode", 0, "1", "+1 forward, 0 stuck, -1 backward, +-2 starting",
            values=(-2, -1, 0, 1, 2),
        )  # fmt: skip
        sa = self.variable("sa", "", "stuck: the friction force; else the acceleration")
        stuck = mode == 0  # relations on the mode alone: constant between events
        direction = ca.if_else(mode > 0, 1, -1)
        self.equation(der(self.v) == ca.if_else(stuck, 0, sa))
        self.equation(self.f == ca.if_else(stuck, sa, direction * F_C + F_v * self.v))
        forward, backward = self.v > 0, self.v < 0
        held = ca.if_else(stuck, sa, 0)
        m = pre(mode)
        self.mode_equation(
            mode,
            ca.if_else(
                m == 0,
                if_else(held > F_S, 2, if_else(held < -F_S, -2, 0)),
                ca.if_else(
                    m == 1,
                    if_else(backward, 0, 1),
                    ca.if_else(
                        m == -1,
                        if_else(forward, 0, -1),
                        ca.if_else(
                            m == 2,
                            if_else(forward, 1, if_else(ca.if_else(m == 2, sa, 1) < 0, 0, 2)),
                            if_else(backward, -1, if_else(ca.if_else(m == -2, sa, -1) > 0, 0, -2)),
                        ),
                    ),
                ),
            ),
        )


class RotationalStiction(Stiction):
    """:class:`Stiction` between rotational flanges."""

    rotational = True


class RotationalViscousFriction(ViscousFriction):
    """:class:`ViscousFriction` between rotational flanges."""

    rotational = True


class RotationalCoulombFriction(CoulombFriction):
    """:class:`CoulombFriction` between rotational flanges."""

    rotational = True


class RotationalStribeckFriction(StribeckFriction):
    """:class:`StribeckFriction` between rotational flanges."""

    rotational = True


class RotationalDahlFriction(DahlFriction):
    """:class:`DahlFriction` between rotational flanges."""

    rotational = True


class RotationalLuGreFriction(LuGreFriction):
    """:class:`LuGreFriction` between rotational flanges."""

    rotational = True
