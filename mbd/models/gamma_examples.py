"""Library examples for robust Gamma-stability, as closed-loop Systems.

Theory and sources: docs/THEORY.md §13.8.

Each example is a :class:`~mbd.system.System` whose continuous partition is the closed
loop, with the uncertain parameters carrying ``min``/``max`` and a default Gamma region in
``metadata["gamma_region"]`` (keyword arguments of
:func:`mbd.analysis.regions.gamma_region`), so ``mbd gamma MODEL`` works without options:

- ``gamma_seed``: the worked example of docs/THEORY.md §13.8,
  ``W(s) = 1/((39 + 2 q1) s^3 + 54 s^2 + (14.5 + q1) s + 1)``, ``q1`` in ``[0, 1]``, in
  controllable canonical form;
- ``ackermann_bus_guidance``: the track-guided O 305 bus of
  :mod:`mbd.models.vehicles.bus` (mass ``m`` in [9950, 32000] kg, speed ``v`` in
  [1, 20] m/s) under that module's documented lateral-guidance controller (steering
  actuator lag, filtered PD on the sensor displacement), driven by the guideline
  curvature;
- ``joint_servo_pid``: a robot joint driven by a DC motor through a gear, PID position
  control with derivative on the measured velocity, voltage output; payload inertia
  ``J_p`` and viscous joint friction ``b_v`` uncertain (model below).

Joint servo model (our own, joint coordinates, gear ratio ``N`` = motor/joint angle)::

    L i' = u - R i - k_e N w
    (N^2 J_m + J_p) w' = N k_t i - (N^2 b_m + b_v) w
    q' = w,  e_I' = q_ref - q
    u = K_p (q_ref - q) + K_i e_I - K_d w

Its characteristic polynomial is affine in ``(J_p, b_v)``, so the parameter space method
gives exact curves.
"""

from __future__ import annotations

import casadi as ca

from mbd.system import Continuous, Parameter, Signal, System

__all__ = ["JOINT_DATA", "ackermann_bus_guidance", "gamma_seed", "joint_servo_pid"]


def gamma_seed(q1: float = 0.5) -> System:
    """The worked example of THEORY.md §13.8, controllable canonical form; ``q1`` in [0, 1]."""
    x, u, p = ca.SX.sym("x", 3), ca.SX.sym("u"), ca.SX.sym("q1")
    a3, a2, a1, a0 = 39 + 2 * p, 54, 14.5 + p, 1
    xdot = ca.vertcat(x[1], x[2], (u - a0 * x[0] - a1 * x[1] - a2 * x[2]) / a3)
    plant = Continuous.from_sx(
        states=["x1", "x2", "x3"],
        inputs=[Signal("u")],
        outputs=[Signal("y")],
        x=x,
        u=u,
        p=p,
        xdot=xdot,
        y=x[0],
    )
    return System(
        "gamma_seed",
        parameters=[Parameter("q1", q1, "", "uncertain parameter of the worked example", 0, 1)],
        continuous=plant,
        description="worked example W(s) = 1/((39 + 2 q1) s^3 + 54 s^2 + (14.5 + q1) s + 1)",
        metadata={
            "gamma_region": {"hurwitz": True},
            "equations": {
                "transfer function": ["W(s) = 1/((39 + 2 q1) s^3 + 54 s^2 + (14.5 + q1) s + 1)"]
            },
        },
    )


def ackermann_bus_guidance(mass: float = 15000.0, speed: float = 10.0) -> System:
    """The bus with its lateral-guidance controller, closed loop; ``m``, ``v`` uncertain.

    Input: guideline curvature ``kappa`` [1/m] (enters ``psi' = r - v kappa``); output the
    sensor displacement ``y_s``.  Default region: ``Re s < -0.1`` and damping > 0.1.
    """
    from mbd.models.vehicles.bus import (
        BUS_DATA,
        MASS_RANGE,
        SPEED_RANGE,
        ackermann_bus_closed_loop,
    )

    p = ca.SX.sym("p", 2)
    m, v = p[0], p[1]
    a_cl = ackermann_bus_closed_loop(m, v)
    x, kappa = ca.SX.sym("x", 6), ca.SX.sym("kappa")
    disturbance = ca.vertcat(0, 0, 0, -v * kappa, 0, 0)
    xdot = ca.mtimes(a_cl, x) + disturbance
    y_s = x[2] + BUS_DATA["l_s"] * x[3]
    plant = Continuous.from_sx(
        states=["beta", "r", "y", "psi", "delta", "x_filter"],
        inputs=[Signal("kappa", "1/m", description="guideline curvature")],
        outputs=[Signal("y_s", "m", description="displacement at the sensor")],
        x=x,
        u=kappa,
        p=p,
        xdot=xdot,
        y=y_s,
    )
    return System(
        "ackermann_bus_guidance",
        parameters=[
            Parameter("m", mass, "kg", "mass (virtual mass m/mu_road)", *MASS_RANGE),
            Parameter("v", speed, "m/s", "speed", *SPEED_RANGE),
        ],
        continuous=plant,
        description="O 305 bus under lateral guidance (closed loop), uncertain mass and speed",
        metadata={
            "gamma_region": {"sigma": 0.1, "zeta": 0.1},
            "source": "mbd.models.vehicles.bus (Ackermann 1993; SLICOT CTDSX 2.7)",
        },
    )


#: Joint servo data: motor (R, L, k_t = k_e, J_m, b_m), gear N, PID gains.
JOINT_DATA: dict[str, float] = {
    "R": 1.2, "L": 2.5e-3, "k_t": 0.06, "J_m": 2.0e-5, "b_m": 1.0e-5, "N": 100.0,
    "K_p": 60.0, "K_i": 60.0, "K_d": 6.0,
}  # fmt: skip


def joint_servo_pid(J_p: float = 0.2, b_v: float = 0.5) -> System:
    """Robot joint servo loop; payload inertia ``J_p`` in [0.05, 0.5] kg m^2 and viscous
    friction ``b_v`` in [0.1, 2] N m s/rad uncertain.  Input ``q_ref`` [rad], output ``q``.

    Default region: ``Re s < -0.5``, damping > 0.3, ``|s| < 2000`` rad/s.
    """
    names = list(JOINT_DATA)
    p = ca.SX.sym("p", 2 + len(names))
    Jp, bv = p[0], p[1]
    d = {n: p[2 + i] for i, n in enumerate(names)}
    x, q_ref = ca.SX.sym("x", 4), ca.SX.sym("q_ref")
    q, w, i, e_int = x[0], x[1], x[2], x[3]
    u = d["K_p"] * (q_ref - q) + d["K_i"] * e_int - d["K_d"] * w
    J = d["N"] ** 2 * d["J_m"] + Jp
    xdot = ca.vertcat(
        w,
        (d["N"] * d["k_t"] * i - (d["N"] ** 2 * d["b_m"] + bv) * w) / J,
        (u - d["R"] * i - d["k_t"] * d["N"] * w) / d["L"],
        q_ref - q,
    )
    units = {
        "R": "Ohm",
        "L": "H",
        "k_t": "N.m/A",
        "J_m": "kg.m2",
        "b_m": "N.m.s/rad",
        "N": "",
        "K_p": "V/rad",
        "K_i": "V/(rad.s)",
        "K_d": "V.s/rad",
    }
    plant = Continuous.from_sx(
        states=[
            Signal("q", "rad"),
            Signal("w", "rad/s"),
            Signal("i", "A"),
            Signal("e_int", "rad.s", description="integral of the position error"),
        ],
        inputs=[Signal("q_ref", "rad")],
        outputs=[Signal("q_out", "rad")],
        x=x,
        u=q_ref,
        p=p,
        xdot=xdot,
        y=q,
    )
    params = [
        Parameter("J_p", J_p, "kg.m2", "payload inertia at the joint", 0.05, 0.5),
        Parameter("b_v", b_v, "N.m.s/rad", "viscous joint friction", 0.1, 2.0),
    ] + [Parameter(n, JOINT_DATA[n], units[n], tunable=n.startswith("K_")) for n in names]
    return System(
        "joint_servo_pid",
        parameters=params,
        continuous=plant,
        description="robot joint: DC motor + gear, PID position loop; uncertain payload and "
        "friction",
        metadata={"gamma_region": {"sigma": 0.5, "zeta": 0.3, "radius": 2000.0}},
    )
