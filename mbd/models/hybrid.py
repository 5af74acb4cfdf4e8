"""Library models with state events: a bouncing ball and stick-slip friction on a belt.

Both are small enough to have closed-form solutions (derived in
``tests/models/test_hybrid.py``), which is what they are for: references for the event
machinery of :mod:`mbd.events` and :mod:`mbd.event_simulation`.

- :func:`bouncing_ball`: a ball falling under gravity onto a floor, Newton's impact law
  ``v+ = -e v-`` (restitution ``e``) as a re-initialisation at the zero crossing of the
  height, with an impact counter as a mode (the Modelica formulation, M. Tiller,
  *Modelica by Example*, "Bouncing Ball"; the FMI Reference FMUs' ``BouncingBall``).
- :func:`stick_slip`: a mass on a spring, lying on a belt that moves at constant speed,
  with Coulomb sliding friction and stiction (D. Karnopp, "Computer simulation of
  stick-slip friction in mechanical dynamic systems", ASME J. Dyn. Sys. Meas. Control
  107, 1985).  The friction element has the modes of the Modelica Standard Library's
  ``Rotational.Components.BearingFriction`` (Otter, Elmqvist and Mattsson, "Hybrid
  modeling in Modelica based on the synchronous data flow principle", CACSD 1999): sliding
  forward, stuck, sliding backward; stuck while the friction force needed to keep the
  relative velocity at zero is at most the static limit ``F_s``, sliding with
  ``F_c`` against the relative velocity otherwise.  ``stiction=False`` drops the stuck
  mode: the Coulomb law alone, which chatters where it should stick.

Both are written directly in the event IR; :mod:`mbd.models.hybrid_components` writes
the same physics as components (held relations, when/reinit, the ``Stiction`` element),
and the tests compare the two.
"""

from __future__ import annotations

import casadi as ca

from mbd.events import Indicator, hybrid_continuous
from mbd.system import Parameter, Signal, System

__all__ = ["bouncing_ball", "stick_slip"]


def bouncing_ball(h0: float = 1.0, e: float = 0.8, g: float = 9.81) -> System:
    """A ball dropped from ``h0`` [m] at rest onto a floor with restitution ``e``.

    States ``h`` (height) and ``v`` (upward velocity); indicator ``floor = h`` (falling);
    at impact ``h := 0``, ``v := -e v`` and the mode ``impacts`` counts up.  The impacts accumulate
    at ``t = sqrt(2 h0 / g) (1 + 2 e / (1 - e))`` (Zeno), where the run stops with a
    chattering error.
    """
    x, m = ca.SX.sym("x", 2), ca.SX.sym("impacts")
    p = ca.SX.sym("p", 2)
    g_, e_ = p[0], p[1]
    h, v = x[0], x[1]
    hits = ca.logic_and(h <= 0, v < 0)  # false again after the bounce: iteration settles
    plant = hybrid_continuous(
        states=[
            Signal("h", "m", start=float(h0), description="height above the floor"),
            Signal("v", "m/s", description="upward velocity"),
        ],
        inputs=[],
        outputs=[
            Signal("height", "m", description="height above the floor"),
            Signal("energy", "J/kg", description="mechanical energy per unit mass"),
        ],
        modes=[Signal("impacts", "1", description="impacts so far")],
        indicators=[Indicator("floor", -1, "height above the floor, falling through 0")],
        x=x,
        u=None,
        p=p,
        m=m,
        xdot=ca.vertcat(v, -g_),
        y=ca.vertcat(h, g_ * h + v * v / 2),
        zc=h,
        m_next=ca.if_else(hits, m + 1, m),
        # the contact is at h = 0; the located crossing lies a rounding error below it
        x_next=ca.vertcat(ca.if_else(hits, 0.0, h), ca.if_else(hits, -e_ * v, v)),
    )
    return System(
        "bouncing_ball",
        parameters=[
            Parameter("g", float(g), "m/s^2", "gravitational acceleration", tunable=False),
            Parameter("e", float(e), "1", "coefficient of restitution", min=0.0, max=1.0),
        ],
        continuous=plant,
        description="ball bouncing on a floor: restitution as a re-initialisation at impact",
        metadata={
            "equations": {
                "continuous": ["der(h) = v", "der(v) = -g"],
                "events": ["when h crosses 0 falling: v := -e v, impacts := impacts + 1"],
            }
        },
    )


def stick_slip(
    m: float = 1.0,
    k: float = 100.0,
    F_s: float = 3.0,
    F_c: float = 2.0,
    v_belt: float = 0.1,
    *,
    stiction: bool = True,
) -> System:
    """A mass ``m`` on a spring ``k`` to a wall, lying on a belt moving at ``v_belt``.

    States ``x`` (spring elongation) and ``v``; mode ``friction_mode`` = ``+1`` sliding
    forward (``v > v_belt``), ``0`` stuck, ``-1`` sliding backward; it starts at rest,
    sliding backward.  The friction force on the mass is ``-F_c friction_mode`` while
    sliding and the needed force ``k x`` while stuck (the belt does not accelerate).
    Indicators (each positive while its mode holds, falling through zero when it ends):
    ``slip_velocity = friction_mode (v - v_belt)`` while sliding, ``stiction_margin =
    F_s - |k x|`` while stuck.  At a crossing the new mode is stuck if ``|k x| <= F_s``,
    else sliding in the direction of the net force (``-sign(k x)``); entering the stuck
    mode sets ``v := v_belt``.  With ``stiction=False`` there is no stuck mode: at the
    crossing the direction flips.
    """
    x = ca.SX.sym("x", 2)
    mode = ca.SX.sym("friction_mode")
    p = ca.SX.sym("p", 5)
    m_, k_, Fs, Fc, vb = (p[i] for i in range(5))
    pos, vel = x[0], x[1]
    v_rel = vel - vb
    needed = k_ * pos  # friction force that keeps v = v_belt (m dv/dt = -k x + f = 0)
    stuck = mode == 0
    friction = ca.if_else(stuck, needed, -Fc * mode)
    accel = ca.if_else(stuck, 0.0, (-k_ * pos + friction) / m_)
    slip_ended = ca.logic_and(ca.logic_not(stuck), mode * v_rel <= 0)
    if stiction:
        break_away = ca.logic_and(stuck, ca.fabs(needed) > Fs)
        holds = ca.fabs(needed) <= Fs
        m_next = ca.if_else(
            slip_ended,
            ca.if_else(holds, 0.0, -ca.sign(needed)),
            ca.if_else(break_away, -ca.sign(needed), mode),
        )
        zc = ca.vertcat(
            ca.if_else(stuck, 1.0, mode * v_rel), ca.if_else(stuck, Fs - ca.fabs(needed), 1.0)
        )
        indicators = [
            Indicator("slip_velocity", -1, "relative velocity in the sliding direction"),
            Indicator("stiction_margin", -1, "static limit minus the needed friction force"),
        ]
    else:
        m_next = ca.if_else(slip_ended, -mode, mode)
        zc = mode * v_rel
        indicators = [Indicator("slip_velocity", -1, "relative velocity in the sliding direction")]
    x_next = ca.vertcat(pos, ca.if_else(stuck, vb, vel))  # r sees the updated mode
    plant = hybrid_continuous(
        states=[
            Signal("x", "m", description="spring elongation (mass position)"),
            Signal("v", "m/s", description="mass velocity"),
        ],
        inputs=[],
        outputs=[
            Signal("position", "m", description="mass position"),
            Signal("v_rel", "m/s", description="velocity relative to the belt"),
            Signal("friction", "N", description="friction force on the mass"),
        ],
        modes=[
            Signal(
                "friction_mode",
                "1",
                start=-1.0,
                description="+1 sliding forward, 0 stuck, -1 sliding backward",
            )
        ],
        indicators=indicators,
        x=x,
        u=None,
        p=p,
        m=mode,
        xdot=ca.vertcat(vel, accel),
        y=ca.vertcat(pos, v_rel, friction),
        zc=zc,
        m_next=m_next,
        x_next=x_next,
    )
    return System(
        "stick_slip" if stiction else "coulomb_slip",
        parameters=[
            Parameter("m", float(m), "kg", "mass"),
            Parameter("k", float(k), "N/m", "spring stiffness"),
            Parameter("F_s", float(F_s), "N", "static friction limit (stiction)"),
            Parameter("F_c", float(F_c), "N", "Coulomb (sliding) friction force"),
            Parameter("v_belt", float(v_belt), "m/s", "belt velocity"),
        ],
        continuous=plant,
        description="mass on a spring on a moving belt: Coulomb friction"
        + (" with stiction (stick-slip)" if stiction else " without stiction (chatters)"),
        metadata={
            "equations": {
                "continuous": [
                    "der(x) = v",
                    "m der(v) = -k x + f   (sliding: f = -F_c mode; stuck: der(v) = 0)",
                ],
                "events": [
                    "sliding, v - v_belt crosses 0: stuck if |k x| <= F_s, else -sign(k x)",
                    "stuck, |k x| crosses F_s: sliding in direction -sign(k x)",
                    "entering stuck: v := v_belt",
                ]
                if stiction
                else ["v - v_belt crosses 0: the sliding direction flips"],
            }
        },
    )
