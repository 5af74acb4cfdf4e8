"""Library models with events written as components: relations, modes, when and reinit.

The same physics as the hand-written event models of :mod:`mbd.models.hybrid`, here
declared with the modelling surface of :mod:`mbd.models.relations` and flattened by
:func:`mbd.models.flatten`, which emits the event partition itself (docs/THEORY.md §1.7):

- :func:`bouncing_ball_when`: Modelica's bouncing ball, ``when h < 0 then reinit(v, -e
  pre(v))`` (M. Tiller, *Modelica by Example*, "Bouncing Ball"), with an impact counter;
- :func:`stick_slip_modes`: the mass on a spring on a moving belt of
  :func:`mbd.models.hybrid.stick_slip` (Karnopp 1985; the modes of the MSL
  ``BearingFriction``), its friction mode defined by a mode equation on held relations and
  a when-clause that re-initialises the velocity to the belt's on sticking;
- :func:`backlash_drive`: a motor inertia driving a load inertia through an ideal gear
  and an :class:`~mbd.models.library.rotational.ElastoBacklash` (gap ``b``, contact
  stiffness ``c``): free flight across the gap, contact located at its edges.
"""

from __future__ import annotations

import casadi as ca

from mbd.models.component import Component, der
from mbd.models.connectors import RealInput, RealOutput
from mbd.models.flatten import flatten
from mbd.models.library.friction import Stiction
from mbd.models.library.rotational import (
    ElastoBacklash,
    IdealGear,
    Inertia,
    SpeedSensor,
    TorqueSource,
)
from mbd.models.library.translational import ConstantSpeed, Fixed, Mass, Spring
from mbd.models.relations import assign, if_else, pre, reinit
from mbd.system import System

__all__ = [
    "BacklashDrive",
    "BeltStickSlip",
    "BouncingBall",
    "StickSlipParts",
    "backlash_drive",
    "bouncing_ball_when",
    "stick_slip_modes",
    "stick_slip_parts",
]


class BouncingBall(Component):
    """A ball in free fall onto a floor at ``h = 0``, Newton's impact law ``v+ = -e v-``."""

    def build(self) -> None:
        g = self.parameter("g", 9.81, "m/s^2", "gravitational acceleration", tunable=False)
        e = self.parameter("e", 0.8, "1", "coefficient of restitution", min=0.0, max=1.0)
        h = self.variable("h", "m", "height above the floor", start=1.0, fixed=True)
        v = self.variable("v", "m/s", "upward velocity", fixed=True)
        impacts = self.mode_variable("impacts", 0, "1", "impacts so far")
        self.equation(der(h) == v)
        self.equation(der(v) == -g)
        self.when(h < 0, reinit(v, -e * pre(v)), assign(impacts, pre(impacts) + 1))


def bouncing_ball_when(h0: float = 1.0, e: float = 0.8, g: float = 9.81) -> System:
    """:class:`BouncingBall` dropped from ``h0`` [m] at rest, flattened."""
    return flatten(
        BouncingBall(h=h0, e=e, g=g),
        "bouncing_ball_when",
        outputs=["h", "v"],
        description="bouncing ball written with when/reinit/pre (flattened events)",
    )


class BeltStickSlip(Component):
    """A mass ``m`` on a spring ``k`` lying on a belt at ``v_belt``: Coulomb friction
    ``F_c`` while sliding, stuck while the force needed, ``k x``, is at most ``F_s``.

    ``friction_mode``: ``+1`` sliding forward, ``0`` stuck, ``-1`` sliding backward
    (start: ``-1``, the belt pulls away under a mass at rest).  Held relations: the slip
    ends where ``friction_mode (v - v_belt)`` falls to zero; a stuck mass breaks away where
    ``|k x|`` rises past ``F_s`` (a relation gated by the stuck mode, so it does not
    cross while sliding).  On sticking the velocity is re-initialised to the belt's.
    """

    def build(self) -> None:
        m = self.parameter("m", 1.0, "kg", "mass")
        k = self.parameter("k", 100.0, "N/m", "spring stiffness")
        F_s = self.parameter("F_s", 3.0, "N", "static friction limit (stiction)")
        F_c = self.parameter("F_c", 2.0, "N", "Coulomb (sliding) friction force")
        v_belt = self.parameter("v_belt", 0.1, "m/s", "belt velocity")
        self.require(F_s >= F_c, "the static limit is at least the sliding friction")
        x = self.variable("x", "m", "spring elongation (mass position)", fixed=True)
        v = self.variable("v", "m/s", "mass velocity", fixed=True)
        self.v_rel = self.variable("v_rel", "m/s", "velocity relative to the belt")
        self.friction = self.variable("friction", "N", "friction force on the mass")
        mode = self.mode_variable(
            "friction_mode", -1, "1", "+1 sliding forward, 0 stuck, -1 backward"
        )
        stuck = mode == 0  # a relation on a mode: constant between events, no crossing
        needed = k * x  # the friction force that keeps the mass moving with the belt
        self.equation(self.v_rel == v - v_belt)
        self.equation(self.friction == ca.if_else(stuck, needed, -F_c * mode))
        self.equation(der(x) == v)
        self.equation(m * der(v) == ca.if_else(stuck, 0, -k * x + self.friction))
        slip_ended = ca.logic_and(ca.logic_not(stuck), mode * self.v_rel <= 0)
        breaks_away = ca.if_else(stuck, ca.fabs(needed), 0) > F_s
        direction = -ca.sign(needed)
        self.mode_equation(
            mode,
            if_else(
                slip_ended,
                ca.if_else(ca.fabs(needed) <= F_s, 0, direction),
                if_else(breaks_away, direction, pre(mode)),
            ),
        )
        self.when(slip_ended, reinit(v, v_belt))


def stick_slip_modes(
    m: float = 1.0,
    k: float = 100.0,
    F_s: float = 3.0,
    F_c: float = 2.0,
    v_belt: float = 0.1,
) -> System:
    """:class:`BeltStickSlip`, flattened (parameters as :func:`mbd.models.hybrid.stick_slip`)."""
    return flatten(
        BeltStickSlip(m=m, k=k, F_s=F_s, F_c=F_c, v_belt=v_belt),
        "stick_slip_modes",
        outputs=["x", "v", "v_rel", "friction"],
        description="stick-slip on a belt written with modes and held relations",
    )


class StickSlipParts(Component):
    """The belt of :class:`BeltStickSlip` built from library parts: a wall, a spring, a
    mass, a :class:`~mbd.models.library.friction.Stiction` element and a
    :class:`~mbd.models.library.translational.ConstantSpeed` belt; the flattener solves the
    element's loop (mass, friction force, acceleration) for each of its modes."""

    def build(self) -> None:
        self.wall = Fixed()
        self.spring = Spring(c=100.0)
        self.mass = Mass(m=1.0, s={"start": 0.0, "fixed": True}, v={"start": 0.0, "fixed": True})
        self.friction = Stiction(F_C=2.0, F_S=3.0, stick_mode=-1)  # the belt pulls away
        self.belt = ConstantSpeed(v_fixed=0.1)
        self.connect(self.wall.flange, self.spring.flange_a)
        self.connect(self.spring.flange_b, self.mass.flange_a)
        self.connect(self.mass.flange_b, self.friction.flange_b)
        self.connect(self.belt.flange, self.friction.flange_a)


def stick_slip_parts(
    m: float = 1.0,
    k: float = 100.0,
    F_s: float = 3.0,
    F_c: float = 2.0,
    v_belt: float = 0.1,
) -> System:
    """:class:`StickSlipParts`, flattened (parameters as :func:`mbd.models.hybrid.stick_slip`)."""
    parts = StickSlipParts(
        **{"mass.m": m, "spring.c": k, "friction.F_S": F_s, "friction.F_C": F_c,
           "belt.v_fixed": v_belt}
    )  # fmt: skip
    return flatten(
        parts,
        "stick_slip_parts",
        outputs=["mass.s", "mass.v", "friction.v", "friction.f"],
        description="stick-slip on a belt from library parts with a Stiction element",
    )


class BacklashDrive(Component):
    """Motor inertia -> ideal gear -> elasto-backlash -> load inertia.

    Inputs ``tau_motor`` (on the motor) and ``tau_load`` (on the load); outputs the motor
    and load speeds.  Modifiers reach the parts: ``motor.J``, ``gear.ratio``,
    ``backlash.b``, ``backlash.c``, ``backlash.d``, ``load.J``, start values ``motor.w``,
    ``load.w``, ``motor.phi``, ``load.phi``.
    """

    def build(self) -> None:
        self.tau_motor = RealInput("N.m", "motor torque")
        self.tau_load = RealInput("N.m", "torque on the load")
        self.w_motor = RealOutput("rad/s", "motor speed")
        self.w_load = RealOutput("rad/s", "load speed")
        self.drive, self.disturbance = TorqueSource(), TorqueSource()
        self.motor = Inertia(J=1e-4)
        self.gear = IdealGear(ratio=10.0)
        self.backlash = ElastoBacklash(b=0.01, c=1e4, d=0.0)
        self.load = Inertia(J=0.05)
        self.motor_speed, self.load_speed = SpeedSensor(), SpeedSensor()
        self.connect(self.tau_motor, self.drive.tau)
        self.connect(self.tau_load, self.disturbance.tau)
        self.connect(self.drive.flange, self.motor.flange_a)
        self.connect(self.motor.flange_b, self.gear.flange_a)
        self.connect(self.gear.flange_b, self.backlash.flange_a)
        self.connect(self.backlash.flange_b, self.load.flange_a)
        self.connect(self.load.flange_b, self.disturbance.flange)
        self.connect(self.motor.flange_b, self.motor_speed.flange)
        self.connect(self.load.flange_b, self.load_speed.flange)
        self.connect(self.motor_speed.w, self.w_motor)
        self.connect(self.load_speed.w, self.w_load)


def backlash_drive(
    J_motor: float = 1e-4,
    ratio: float = 10.0,
    b: float = 0.01,
    c: float = 1e4,
    d: float = 0.0,
    J_load: float = 0.05,
    w_motor0: float = 10.0,
) -> System:
    """:class:`BacklashDrive` with its parts' parameters; the motor starts at ``w_motor0``
    [rad/s], the load at rest, the backlash in the middle of its gap: with no torques the
    gear output crosses half the gap and strikes the load, which takes most of the
    momentum; metadata duration 50 ms, four impacts back and forth)."""
    drive = BacklashDrive(
        **{
            "motor.J": J_motor,
            "gear.ratio": ratio,
            "backlash.b": b,
            "backlash.c": c,
            "backlash.d": d,
            "load.J": J_load,
            "motor.w": w_motor0,
            "motor.phi": 0.0,
            "load.phi": 0.0,
            "load.w": 0.0,
        }
    )
    return flatten(
        drive,
        "backlash_drive",
        outputs=["backlash.phi_rel", "backlash.tau"],
        description="motor, gear and load with an elastic backlash: contact as state events",
    ).with_metadata(duration=0.05)
