"""The linear single-track (bicycle) model of lateral vehicle dynamics.

Theory and sources: docs/THEORY.md §12.1.

States are the side-slip angle ``beta`` at the centre of gravity and the yaw rate ``r``;
the input is the front road-wheel angle ``delta``.  With mass ``m``, yaw inertia ``J``,
speed ``v``, axle cornering stiffnesses ``c_f``, ``c_r`` (both wheels of an axle) and
distances ``l_f``, ``l_r`` from the centre of gravity to the axles::

    beta' = -(c_f + c_r)/(m v) beta + (-1 + (c_r l_r - c_f l_f)/(m v^2)) r + c_f/(m v) delta
    r'    = (c_r l_r - c_f l_f)/J beta - (c_f l_f^2 + c_r l_r^2)/(J v) r + c_f l_f/J delta

(Ackermann et al., *Robust Control*, Springer 1993, ch. 1; Rajamani, *Vehicle Dynamics
and Control*, 2nd ed., Springer 2012, sec. 2.3).  The formulas are plain arithmetic, so
:func:`single_track_matrices` returns numbers, CasADi or SymPy matrices depending on its
arguments (mass and speed are the uncertain parameters of robust analysis).

:func:`single_track` builds the plant as a System with heading and lateral offset
relative to a lane of curvature ``kappa`` added, and a choice of tyre: ``"linear"``
(exactly the model above) or ``"pacejka"`` (magic-formula axle forces, nonlinear slip
kinematics; same linearisation at straight driving).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from mbd.models.vehicles._symbolic import matrix
from mbd.models.vehicles.tyres import DRY_TARMAC, linear_lateral_force, pacejka_lateral_force
from mbd.system import Continuous, ModelError, Parameter, Signal, System

__all__ = [
    "GRAVITY",
    "UnknownTyreModel",
    "single_track",
    "single_track_matrices",
    "understeer_gradient",
    "yaw_rate_gain",
]

GRAVITY = 9.81
TYRES = ("linear", "pacejka")


class UnknownTyreModel(ModelError, LookupError):
    """A tyre option that the single-track model does not have."""


def single_track_matrices(
    m: Any, v: Any, J: Any, c_f: Any, c_r: Any, l_f: Any, l_r: Any
) -> tuple[Any, Any]:
    """State matrices ``(A, B)`` of the linear single-track model.

    Parameters
    ----------
    m, v, J:
        Mass [kg], speed [m/s] (nonzero), yaw moment of inertia [kg m^2].
    c_f, c_r:
        Cornering stiffness of the front and rear axle [N/rad] (both wheels together).
    l_f, l_r:
        Distance from the centre of gravity to the front and rear axle [m].

    Returns
    -------
    A, B:
        2x2 and 2x1 matrices for ``x = (beta, r)``, ``u = delta``; NumPy, CasADi SX or
        SymPy according to the arguments.
    """
    a11 = -(c_f + c_r) / (m * v)
    a12 = -1 + (c_r * l_r - c_f * l_f) / (m * v**2)
    a21 = (c_r * l_r - c_f * l_f) / J
    a22 = -(c_f * l_f**2 + c_r * l_r**2) / (J * v)
    b1 = c_f / (m * v)
    b2 = c_f * l_f / J
    return matrix([[a11, a12], [a21, a22]]), matrix([[b1], [b2]])


def understeer_gradient(m: Any, c_f: Any, c_r: Any, l_f: Any, l_r: Any) -> Any:
    """Understeer gradient ``EG = m (l_r/c_f - l_f/c_r) / l`` [rad/(m/s^2)], ``l = l_f + l_r``.

    In steady cornering ``delta = l/R + EG a_y``; ``EG > 0`` is understeer.
    """
    return m * (l_r / c_f - l_f / c_r) / (l_f + l_r)


def yaw_rate_gain(m: Any, v: Any, c_f: Any, c_r: Any, l_f: Any, l_r: Any) -> Any:
    """Steady-state yaw-rate gain ``r/delta = v / (l + EG v^2)`` [1/s]."""
    return v / (l_f + l_r + understeer_gradient(m, c_f, c_r, l_f, l_r) * v**2)


def single_track(
    name: str,
    *,
    m: float,
    J: float,
    c_f: float,
    c_r: float,
    l_f: float,
    l_r: float,
    speed: float,
    mass_range: tuple[float, float] | None = None,
    speed_range: tuple[float, float] | None = None,
    tyre: str = "linear",
    description: str = "",
    metadata: dict | None = None,
) -> System:
    """The single-track plant as a System, at constant longitudinal speed ``v``.

    States ``beta, r, psi, y`` (side slip, yaw rate, heading and lateral offset relative
    to the lane); inputs ``delta`` (front road-wheel angle) and ``kappa`` (lane
    curvature, default 0); outputs ``yaw_rate``, ``a_y``, ``side_slip``,
    ``lateral_offset``, ``heading_error``, the front axle force ``F_yf`` and slip angle
    ``alpha_f`` (for the steering's self-aligning torque).  ``m`` and ``v`` are
    uncertain parameters over ``mass_range`` and ``speed_range``.

    ``tyre="linear"``: ``F_y = c alpha`` with small-angle kinematics, exactly
    :func:`single_track_matrices`.  ``tyre="pacejka"``:
    :func:`~mbd.models.vehicles.tyres.pacejka_lateral_force` on static axle loads
    ``m g l_r / l`` and ``m g l_f / l`` with ``alpha_f = delta - atan((v_y + l_f r)/v)``,
    ``alpha_r = -atan((v_y - l_r r)/v)``, ``v_y = v tan(beta)``.
    """
    if not speed > 0:
        raise ModelError(f"model '{name}': speed must be > 0 m/s (the model divides by it)")
    if tyre not in TYRES:
        raise UnknownTyreModel(
            f"model '{name}': tyre '{tyre}' is unknown; choose one of {', '.join(TYRES)}"
        )
    mr = mass_range or (None, None)
    vr = speed_range or (None, None)
    params = [
        Parameter("m", m, "kg", "vehicle mass", *mr),
        Parameter("v", speed, "m/s", "longitudinal speed (> 0)", *vr),
        Parameter("J", J, "kg m^2", "yaw moment of inertia", tunable=False),
        Parameter("c_f", c_f, "N/rad", "front axle cornering stiffness", tunable=False),
        Parameter("c_r", c_r, "N/rad", "rear axle cornering stiffness", tunable=False),
        Parameter("l_f", l_f, "m", "CG to front axle", tunable=False),
        Parameter("l_r", l_r, "m", "CG to rear axle", tunable=False),
    ]
    if tyre == "pacejka":
        params += [
            Parameter("mu", DRY_TARMAC["mu"], "", "tyre-road friction coefficient"),
            Parameter("C_mf", DRY_TARMAC["C"], "", "magic-formula shape factor", tunable=False),
            Parameter("E_mf", DRY_TARMAC["E"], "", "magic-formula curvature", tunable=False),
        ]
    p = ca.SX.sym("p", len(params))
    pv = {prm.name: p[i] for i, prm in enumerate(params)}
    m_, v_, J_ = pv["m"], pv["v"], pv["J"]
    cf_, cr_, lf_, lr_ = pv["c_f"], pv["c_r"], pv["l_f"], pv["l_r"]
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    beta, r, psi, y = (x[i] for i in range(4))
    delta, kappa = u[0], u[1]
    if tyre == "linear":
        alpha_f = delta - beta - lf_ * r / v_
        alpha_r = -beta + lr_ * r / v_
        F_yf, F_yr = linear_lateral_force(alpha_f, cf_), linear_lateral_force(alpha_r, cr_)
        a_y = (F_yf + F_yr) / m_
        beta_dot = a_y / v_ - r
        r_dot = (lf_ * F_yf - lr_ * F_yr) / J_
        y_dot = v_ * (beta + psi)
        forces = "F_yf = c_f alpha_f, F_yr = c_r alpha_r"
    else:
        v_y = v_ * ca.tan(beta)
        alpha_f = delta - ca.atan((v_y + lf_ * r) / v_)
        alpha_r = -ca.atan((v_y - lr_ * r) / v_)
        l = lf_ + lr_
        mu_, C_, E_ = pv["mu"], pv["C_mf"], pv["E_mf"]
        F_yf = pacejka_lateral_force(alpha_f, cf_, m_ * GRAVITY * lr_ / l, mu_, C_, E_)
        F_yr = pacejka_lateral_force(alpha_r, cr_, m_ * GRAVITY * lf_ / l, mu_, C_, E_)
        a_y = (F_yf * ca.cos(delta) + F_yr) / m_
        beta_dot = ca.cos(beta) ** 2 * (a_y - v_ * r) / v_
        r_dot = (lf_ * F_yf * ca.cos(delta) - lr_ * F_yr) / J_
        y_dot = v_ / ca.cos(beta) * ca.sin(beta + psi)
        forces = "F_y = magic formula(alpha; B = c/(C mu F_z), C_mf, mu F_z, E_mf)"
    xdot = ca.vertcat(beta_dot, r_dot, r - v_ * kappa, y_dot)
    out = ca.vertcat(r, a_y, beta, y, psi, F_yf, alpha_f)
    plant = Continuous.from_sx(
        states=[
            Signal("beta", "rad", description="side-slip angle at the CG"),
            Signal("r", "rad/s", description="yaw rate"),
            Signal("psi", "rad", description="heading relative to the lane"),
            Signal("y", "m", description="lateral offset of the CG from the lane centre"),
        ],
        inputs=[
            Signal("delta", "rad", description="front road-wheel angle", min=-0.6, max=0.6),
            Signal("kappa", "1/m", description="lane curvature"),
        ],
        outputs=[
            Signal("yaw_rate", "rad/s"),
            Signal("a_y", "m/s^2", description="lateral acceleration"),
            Signal("side_slip", "rad"),
            Signal("lateral_offset", "m"),
            Signal("heading_error", "rad"),
            Signal("F_yf", "N", description="front axle lateral force"),
            Signal("alpha_f", "rad", description="front slip angle"),
        ],
        x=x,
        u=u,
        p=p,
        xdot=xdot,
        y=out,
    )
    meta = {
        "equations": {
            "continuous": [
                "m v (beta' + r) = F_yf + F_yr   (Pacejka: F_yf cos(delta) + F_yr)",
                "J r' = l_f F_yf - l_r F_yr",
                "psi' = r - v kappa",
                "y' = v (beta + psi)   (Pacejka: v sin(beta + psi)/cos(beta))",
                forces,
            ]
        },
        "tyre": tyre,
        **(metadata or {}),
    }
    return System(name, parameters=params, continuous=plant, description=description, metadata=meta)
