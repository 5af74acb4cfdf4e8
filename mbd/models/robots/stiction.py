"""A robot arm plant whose joint friction sticks: the MSL ``BearingFriction`` modes per joint.

Theory and sources: docs/THEORY.md §8.4.  Each joint ``i`` has a mode ``mode_qi``: ``+1``
sliding forward, ``0`` stuck, ``-1`` sliding backward (the modes of the Modelica Standard
Library's ``Rotational.Components.BearingFriction``; M. Otter, H. Elmqvist, S. E.
Mattsson, "Hybrid modeling in Modelica based on the synchronous data flow principle",
CACSD 1999).  With ``S`` the diagonal of stuck joints and ``F = I - S``:

- sliding joints carry the arm's friction ``|G| (B |G| q' + Tc)``, the Coulomb level
  ``Tc_plus`` or ``Tc_minus`` chosen by the mode (so it is right at the breakaway instant,
  where ``q' = 0``);
- stuck joints have ``q'' = 0``: ``(F H F + S) q'' = F (tau - C q' - g - f_slide)``,
  whose matrix is symmetric positive definite for every ``S`` (the free joints' principal
  block of ``H``, ones on the stuck diagonal), so it is solved by the same symbolic
  Cholesky as the smooth plant;
- the friction torque a stuck joint needs is ``tau_i - (H q'' + C q' + g)_i``; it stays
  stuck while that lies within the static limits ``|G| Ts_minus <= f <= |G| Ts_plus``.

Events: a sliding joint whose velocity crosses zero against its direction (indicator
``mode qd``, falling) becomes stuck, and its velocity is re-initialised to exactly 0; a
stuck joint whose needed torque leaves the static limits (indicator: the margin to the
nearer limit, falling) slides in the direction of that torque.  The event iteration
settles the joints together: a joint stuck at one pass is tested against its limits at
the next.  The static limits default to the Coulomb levels (MSL ``peak = 1``).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from mbd.events import Indicator, hybrid_continuous
from mbd.models.robots.arm import RobotArm, spd_solve
from mbd.models.robots.newton_euler import Payload
from mbd.system import Parameter, Signal, System

__all__ = ["stiction_plant"]


def stiction_plant(arm: RobotArm, name: str | None = None) -> System:
    """The plant of ``arm`` (states ``q_i``, ``qd_i``; inputs ``tau_i``) with stiction.

    Parameters: those of :meth:`RobotArm.plant` and, per joint, the static limits
    ``Ts_plus_qi`` (> 0) and ``Ts_minus_qi`` (< 0) [N m, motor side, as ``Tc``].
    """
    n, names = arm.n, arm.joint_names
    q, qd, tau = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("tau", n)
    mode = ca.SX.sym("mode", n)
    m_p = ca.SX.sym("payload")
    B, Tp, Tm, Sp, Sm = (
        ca.SX.sym(s, n) for s in ("B", "Tc_plus", "Tc_minus", "Ts_plus", "Ts_minus")
    )
    payload = Payload(m_p, arm.tool[:3, 3])
    H = arm.symbolic_mass_matrix(q, payload=payload)
    bias = arm.symbolic_dynamics(q, qd, ca.SX.zeros(n), payload=payload, friction=False)
    gear = ca.DM([abs(link.G) for link in arm.links])

    def each(fn: Any) -> ca.SX:
        return ca.vertcat(*[fn(i) for i in range(n)])

    stuck = each(lambda i: mode[i] == 0)
    free = 1 - stuck
    coulomb = each(lambda i: ca.if_else(mode[i] > 0, Tp[i], ca.if_else(mode[i] < 0, Tm[i], 0)))
    f_slide = gear * (B * gear * qd + coulomb)
    M = ca.diag(free) @ H @ ca.diag(free) + ca.diag(stuck)
    qdd = spd_solve(M, free * (tau - bias - f_slide))
    needed = tau - bias - H @ qdd  # the friction torque that holds a stuck joint
    upper, lower = gear * Sp, gear * Sm
    margin = ca.fmin(upper - needed, needed - lower)
    mode_next = each(
        lambda i: ca.if_else(
            ca.logic_and(free[i], mode[i] * qd[i] < 0),  # the slip ended: stuck, tested next
            0,
            ca.if_else(
                ca.logic_and(stuck[i], margin[i] < 0),  # breaks away towards its torque
                ca.if_else(needed[i] > upper[i], 1, -1),
                mode[i],
            ),
        )
    )
    qd_next = each(lambda i: ca.if_else(mode[i] == 0, 0, qd[i]))  # r sees the updated modes
    friction = each(lambda i: ca.if_else(stuck[i], needed[i], f_slide[i]))
    zc = ca.vertcat(
        each(lambda i: ca.if_else(stuck[i], 1, mode[i] * qd[i])),
        each(lambda i: ca.if_else(stuck[i], margin[i], 1)),
    )

    units = [link.unit for link in arm.links]
    eunits = [link.effort_unit for link in arm.links]
    states = [Signal(k, u, description=f"joint {k} position") for k, u in zip(names, units)]
    states += [
        Signal(f"qd{i + 1}", f"{u}/s", description=f"joint {k} velocity")
        for i, (k, u) in enumerate(zip(names, units))
    ]
    outputs = states + [
        Signal(f"friction_{k}", e, description=f"joint {k} friction force/torque (joint side)")
        for k, e in zip(names, eunits)
    ]
    params = [
        Parameter("payload", 0.0, "kg", "payload point mass at the tool point", min=0.0,
                  max=arm.payload_max),
    ]  # fmt: skip
    for i, link in enumerate(arm.links):
        on, k = arm.friction, names[i]
        tc = link.Tc if on else (0.0, 0.0)
        params += [
            Parameter(f"B_{k}", link.B if on else 0.0, "N m s/rad",
                      f"motor viscous friction of joint {k} (motor side)"),
            Parameter(f"Tc_plus_{k}", tc[0], "N m", f"Coulomb friction of joint {k}, qd > 0"),
            Parameter(f"Tc_minus_{k}", tc[1], "N m", f"Coulomb friction of joint {k}, qd < 0"),
            Parameter(f"Ts_plus_{k}", tc[0], "N m",
                      f"static friction limit of joint {k}, forward (motor side)"),
            Parameter(f"Ts_minus_{k}", tc[1], "N m",
                      f"static friction limit of joint {k}, backward (motor side)"),
        ]  # fmt: skip
    p = ca.vertcat(m_p, *[ca.vertcat(B[i], Tp[i], Tm[i], Sp[i], Sm[i]) for i in range(n)])
    x = ca.vertcat(q, qd)
    indicators = [Indicator(f"slip_{k}", -1, f"joint {k} velocity in its sliding direction")
                  for k in names]  # fmt: skip
    indicators += [
        Indicator(f"stiction_{k}", -1, f"joint {k}: margin of the needed torque to its limit")
        for k in names
    ]
    cont = hybrid_continuous(
        states=states,
        inputs=[
            Signal(f"tau{i + 1}", e, description=f"joint {k} drive force/torque")
            for i, (k, e) in enumerate(zip(names, eunits))
        ],
        outputs=outputs,
        modes=[
            Signal(f"mode_{k}", "1", 0.0, f"joint {k}: +1 forward, 0 stuck, -1 backward")
            for k in names
        ],  # fmt: skip
        indicators=indicators,
        x=x,
        u=tau,
        p=p,
        m=mode,
        xdot=ca.vertcat(qd, qdd),
        y=ca.vertcat(x, friction),
        zc=zc,
        m_next=mode_next,
        x_next=ca.vertcat(q, qd_next),
    )
    meta: dict[str, Any] = {
        "robot": {"dof": n, "joints": "".join(link.joint for link in arm.links)},
        "equations": {
            "continuous": [
                "(F H F + S) qdd = F (tau - C qd - g - f_slide),  S = diag(mode == 0), F = I - S",
                "f_slide = |G| (B |G| qd + Tc(mode)),  f_stuck = tau - (H qdd + C qd + g)",
            ],
            "events": [
                "sliding, mode qd crosses 0 falling: stuck (qd := 0), then tested",
                "stuck, f leaves [|G| Ts_minus, |G| Ts_plus]: sliding in the direction of f",
            ],
        },
    }
    return System(
        name or f"{arm.name}_stiction",
        parameters=params,
        continuous=cont,
        description=(arm.description or f"{n}-DOF serial robot arm")
        + ", joint friction with stiction (stuck/sliding modes)",
        metadata=meta,
    )
