"""Per-joint DC-motor servo drives and their three-loop cascade (docs/THEORY.md §7, §8).

Drive, in joint coordinates (gear ratio ``N`` = motor angle / joint angle; for a
prismatic joint ``N`` is in rad/m):

- armature: ``L i' = u - R i - k_e N q'``;
- the motor delivers ``N k_t i - N^2 (J_m q'' + b_m q') - tau_f(q')`` to the joint, so a
  rigid load ``H(q) q'' + h(q, q') = tau`` becomes
  ``(H + N^2 J_m) q'' + h + N^2 b_m q' + tau_f = N k_t i``;
- friction (Stribeck + Coulomb + viscous, docs/THEORY.md §8.1)
  ``tau_f = sgn(q') (F_C + (F_S - F_C) exp(-(q'/v_S)^2)) + F_v q'`` with the sign
  smoothed as ``tanh(q'/v_smooth)`` so that fixed-step integration stays accurate.

Cascade per joint, innermost first (designed in that order by
:func:`mbd.models.robots.servo_tuning.tune_cascade`):

- current PI: ``u = K_pi (i_ref - i) + I_i + k_e N q'`` (back-EMF feed-forward),
  saturated at ``+-u_max``;
- velocity PI in I-P form: ``tau = tau_ff + K_pv (q'_ref - q') + I_v`` with
  ``I_v' = K_iv (v_ref - q')``, ``i_ref = tau / (N k_t)`` saturated at ``+-i_max``;
- position P (or PI): ``v_ref = q'_ref + K_pp (q_ref - q) (+ I_p)``, ``I_p' = K_ip e``.

With exact feed-forward the tracking error obeys
``J e''' + (b + K_pv) e'' + K_iv e' + K_iv K_pp e = 0`` (current loop ideal), the
polynomial the tuner places.  Both integrators have back-calculation anti-windup with
tracking gain ``K_i / K_p``.  The discrete form (period ``Ts``) integrates with forward
Euler, so the controller is a pure function of ``(z, u, p)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import casadi as ca

from mbd.models.library.friction import stribeck
from mbd.system import Continuous, Discrete, InconsistentSystem, Parameter, Signal, System

__all__ = [
    "CascadeGains",
    "DCDrive",
    "ParameterTable",
    "cascade_law",
    "current_law",
    "drive_dynamics",
    "drive_plant",
    "friction_torque",
    "position_law",
    "servo_loop",
    "velocity_law",
]


class ParameterTable:
    """Collects :class:`Parameter` objects and their CasADi symbols in ``p`` order."""

    def __init__(self) -> None:
        self.parameters: list[Parameter] = []
        self._sym: dict[str, ca.SX] = {}

    def add(self, param: Parameter) -> ca.SX:
        """Append ``param``; returns its symbol."""
        if param.name in self._sym:
            raise InconsistentSystem(f"parameter '{param.name}' added twice")
        self.parameters.append(param)
        self._sym[param.name] = ca.SX.sym(param.name)
        return self._sym[param.name]

    def __getitem__(self, name: str) -> ca.SX:
        return self._sym[name]

    @property
    def vector(self) -> ca.SX:
        return ca.vertcat(*(self._sym[p.name] for p in self.parameters))


@dataclass(frozen=True)
class DCDrive:
    """Nominal data of one joint drive: DC motor, gearbox, joint friction, limits.

    Friction values ``F_c, F_s, F_v`` are uncertain by ``+-friction_uncertainty``
    (relative) in the parameters the drive contributes.
    """

    R: float = 1.0  # armature resistance [ohm]
    L: float = 2e-3  # armature inductance [H]
    k_t: float = 0.1  # torque constant [N m/A]
    k_e: float = 0.1  # back-EMF constant [V s/rad]
    J_m: float = 5e-5  # rotor + gear input inertia [kg m^2]
    b_m: float = 1e-5  # motor viscous damping [N m s/rad]
    N: float = 100.0  # gear ratio, motor angle / joint coordinate
    u_max: float = 48.0  # supply voltage [V]
    i_max: float = 10.0  # peak current [A]
    F_c: float = 1.0  # Coulomb friction at the joint [N m or N]
    F_s: float = 1.5  # break-away (static) friction at the joint
    v_s: float = 0.05  # Stribeck velocity [rad/s or m/s]
    F_v: float = 0.5  # viscous friction at the joint [N m s/rad or N s/m]
    v_smooth: float = 0.01  # velocity scale of the smoothed sign
    friction_uncertainty: float = 0.3
    prismatic: bool = False  # joint-side units N, m/s (gear ratio in rad/m)

    _UNITS = {
        "R": ("ohm", "armature resistance"),
        "L": ("H", "armature inductance"),
        "k_t": ("N.m/A", "motor torque constant"),
        "k_e": ("V.s/rad", "motor back-EMF constant"),
        "J_m": ("kg.m2", "rotor and gear input inertia"),
        "b_m": ("N.m.s/rad", "motor viscous damping"),
        "N": ("1", "gear ratio (motor angle / joint coordinate)"),
        "u_max": ("V", "drive supply voltage"),
        "i_max": ("A", "peak motor current"),
        "F_c": ("N.m", "Coulomb friction at the joint"),
        "F_s": ("N.m", "break-away friction at the joint"),
        "v_s": ("rad/s", "Stribeck velocity"),
        "F_v": ("N.m.s/rad", "viscous friction at the joint"),
        "v_smooth": ("rad/s", "velocity scale of the smoothed friction sign"),
    }

    _PRISMATIC_UNITS = {
        "N": "rad/m",
        "F_c": "N",
        "F_s": "N",
        "v_s": "m/s",
        "F_v": "N.s/m",
        "v_smooth": "m/s",
    }

    @property
    def reflected_inertia(self) -> float:
        """``N^2 J_m``: the rotor inertia seen at the joint."""
        return self.N**2 * self.J_m

    def parameters(self, joint: str) -> list[Parameter]:
        """The drive's parameters named ``<field>_<joint>`` (friction uncertain)."""
        out = []
        for f in fields(self):
            if f.name in ("friction_uncertainty", "prismatic"):
                continue
            value = getattr(self, f.name)
            unit, text = self._UNITS[f.name]
            if self.prismatic:
                unit = self._PRISMATIC_UNITS.get(f.name, unit)
            lo = hi = None
            if f.name in ("F_c", "F_s", "F_v"):
                lo = value * (1 - self.friction_uncertainty)
                hi = value * (1 + self.friction_uncertainty)
            out.append(
                Parameter(f"{f.name}_{joint}", value, unit, f"joint {joint}: {text}", lo, hi, False)
            )
        return out

    def symbols(self, table: ParameterTable, joint: str) -> dict[str, ca.SX]:
        """Add the drive's parameters to ``table``; returns ``{field: symbol}``."""
        return {p.name.rsplit("_", 1)[0]: table.add(p) for p in self.parameters(joint)}


@dataclass(frozen=True)
class CascadeGains:
    """Gains of one joint's cascade (joint-side units: torque in N m or N)."""

    K_pp: float  # position P [1/s]
    K_pv: float  # velocity P [N m s/rad]
    K_iv: float  # velocity I [N m/rad]
    K_pi: float  # current P [V/A]
    K_ii: float  # current I [V/(A s)]
    K_ip: float = 0.0  # position I [1/s^2] (0: P position loop)

    _UNITS = {
        "K_pp": "1/s",
        "K_pv": "N.m.s/rad",
        "K_iv": "N.m/rad",
        "K_pi": "V/A",
        "K_ii": "V/(A.s)",
        "K_ip": "1/s2",
    }

    def parameters(self, joint: str) -> list[Parameter]:
        """Tunable parameters named ``<gain>_<joint>``."""
        return [
            Parameter(f"{k}_{joint}", v, self._UNITS[k], f"joint {joint}: cascade gain {k}")
            for k, v in asdict(self).items()
        ]

    def symbols(self, table: ParameterTable, joint: str) -> dict[str, ca.SX]:
        return {p.name.rsplit("_", 1)[0]: table.add(p) for p in self.parameters(joint)}


def friction_torque(qd: Any, d: Mapping[str, Any]) -> Any:
    """Smoothed Stribeck friction ``tau_f(q')`` from drive data ``d`` (numbers or SX).

    :func:`~mbd.models.library.friction.stribeck` with exponent 2 and the sign smoothed
    as ``tanh(q'/v_smooth)``.
    """
    sign = ca.tanh(qd / d["v_smooth"])
    return stribeck(qd, d["F_c"], d["F_s"], d["v_s"], 2.0, d["F_v"], sign=sign)


def drive_dynamics(qd: Any, i: Any, u: Any, d: Mapping[str, Any]) -> tuple[Any, Any, Any]:
    """Drive terms for one joint.

    Returns ``(tau, J_reflected, di_dt)``: the torque available at the joint apart from
    the reflected rotor inertia, ``tau = N k_t i - N^2 b_m q' - tau_f(q')``, the
    reflected inertia ``N^2 J_m`` to add to the load's mass matrix, and ``i'``.
    """
    tau = d["N"] * d["k_t"] * i - d["N"] ** 2 * d["b_m"] * qd - friction_torque(qd, d)
    di = (u - d["R"] * i - d["k_e"] * d["N"] * qd) / d["L"]
    return tau, d["N"] ** 2 * d["J_m"], di


def _tracking_gain(K_i: Any, K_p: Any) -> Any:
    """Back-calculation gain ``K_i / K_p``; 0 (plain clamping of the output) when ``K_p = 0``."""
    return ca.if_else(K_p > 0, K_i / ca.fmax(K_p, 1e-300), 0)


def position_law(*, q_ref: Any, qd_ref: Any, q: Any, I_p: Any, gains: Mapping[str, Any]) -> Any:
    """The position loop's speed reference ``v_ref = q'_ref + K_pp (q_ref - q) (+ I_p)``."""
    return qd_ref + gains["K_pp"] * (q_ref - q) + (0 if I_p is None else I_p)


def velocity_law(
    *,
    v_ref: Any,
    qd_ref: Any,
    tau_ff: Any,
    qd: Any,
    I_v: Any,
    gains: Mapping[str, Any],
    drive: Mapping[str, Any],
) -> tuple[Any, Any, Any]:
    """The velocity I-P loop: the current reference ``i_ref``, ``I_v'`` (anti-windup) and
    the torque demand ``tau``."""
    g, d = gains, drive
    tau = tau_ff + g["K_pv"] * (qd_ref - qd) + I_v
    i_lin = tau / (d["N"] * d["k_t"])
    i_ref = ca.fmin(ca.fmax(i_lin, -d["i_max"]), d["i_max"])
    rate = (
        g["K_iv"] * (v_ref - qd)
        + _tracking_gain(g["K_iv"], g["K_pv"]) * (i_ref - i_lin) * d["N"] * d["k_t"]
    )
    return i_ref, rate, tau


def current_law(
    *, i_ref: Any, i: Any, qd: Any, I_i: Any, gains: Mapping[str, Any], drive: Mapping[str, Any]
) -> tuple[Any, Any]:
    """The current PI loop: the saturated voltage ``u`` and ``I_i'`` (anti-windup)."""
    g, d = gains, drive
    u_lin = g["K_pi"] * (i_ref - i) + I_i + d["k_e"] * d["N"] * qd
    u = ca.fmin(ca.fmax(u_lin, -d["u_max"]), d["u_max"])
    return u, g["K_ii"] * (i_ref - i) + _tracking_gain(g["K_ii"], g["K_pi"]) * (u - u_lin)


def cascade_law(
    *,
    q_ref: Any,
    qd_ref: Any,
    tau_ff: Any,
    q: Any,
    qd: Any,
    i: Any,
    integrators: Sequence[Any],
    gains: Mapping[str, Any],
    drive: Mapping[str, Any],
) -> tuple[Any, list[Any], dict[str, Any]]:
    """One joint's cascade as expressions, all three loops at one rate.

    ``integrators`` is ``(I_v, I_i)`` or ``(I_v, I_i, I_p)`` (position PI).  Returns the
    saturated voltage ``u``, the integrators' time derivatives (anti-windup included) and
    the intermediate signals ``{"i_ref", "tau", "v_ref"}``.
    """
    g = gains
    I_v, I_i = integrators[0], integrators[1]
    I_p = integrators[2] if len(integrators) > 2 else None
    v_ref = position_law(q_ref=q_ref, qd_ref=qd_ref, q=q, I_p=I_p, gains=g)
    i_ref, rate_v, tau = velocity_law(
        v_ref=v_ref, qd_ref=qd_ref, tau_ff=tau_ff, qd=qd, I_v=I_v, gains=g, drive=drive
    )
    u, rate_i = current_law(i_ref=i_ref, i=i, qd=qd, I_i=I_i, gains=g, drive=drive)
    rates = [rate_v, rate_i]
    if I_p is not None:
        rates.append(g["K_ip"] * (q_ref - q))
    return u, rates, {"i_ref": i_ref, "tau": tau, "v_ref": v_ref}


_EQUATIONS = [
    "L i' = u - R i - k_e N qd",
    "(J_load + N^2 J_m) qdd = N k_t i - (b_load + N^2 b_m) qd - tau_f(qd)",
    "tau_f = tanh(qd/v_smooth) (F_c + (F_s - F_c) exp(-(qd/v_s)^2)) + F_v qd",
    "v_ref = qd_ref + K_pp (q_ref - q) (+ I_p), I_p' = K_ip (q_ref - q)",
    "tau = tau_ff + K_pv (qd_ref - qd) + I_v, I_v' = K_iv (v_ref - qd) + anti-windup",
    "i_ref = sat(tau / (N k_t), i_max)",
    "u = sat(K_pi (i_ref - i) + I_i + k_e N qd, u_max), I_i' = K_ii (i_ref - i) + anti-windup",
]


def _joint_signals() -> tuple[list[Signal], list[Signal]]:
    states = [
        Signal("q", "rad", description="joint position"),
        Signal("qd", "rad/s", description="joint velocity"),
        Signal("i", "A", description="motor current"),
    ]
    measured = [Signal(f"{s.name}_meas", s.unit, description=f"measured {s.description}")
                for s in states]  # fmt: skip
    return states, measured


def drive_plant(
    drive: DCDrive, J_load: float, *, b_load: float = 0.0, name: str = "dc_drive"
) -> System:
    """One joint's drive with a rigid load: input ``u`` [V], states ``q, qd, i``.

    Outputs ``q_meas, qd_meas, i_meas`` (the sensors) and the joint torque ``tau``
    delivered to the load's inertia-free side.
    """
    tab = ParameterTable()
    d = drive.symbols(tab, "j")
    J_l = tab.add(Parameter("J_load", J_load, "kg.m2", "load inertia at the joint"))
    b_l = tab.add(Parameter("b_load", b_load, "N.m.s/rad", "load viscous damping"))
    q, qd, i, u = (ca.SX.sym(s) for s in ("q", "qd", "i", "u"))
    tau, J_r, di = drive_dynamics(qd, i, u, d)
    states, measured = _joint_signals()
    cont = Continuous.from_sx(
        states=states,
        inputs=[Signal("u", "V", min=-drive.u_max, max=drive.u_max)],
        outputs=measured,
        x=[q, qd, i],
        u=u,
        p=tab.vector,
        xdot=[qd, (tau - b_l * qd) / (J_l + J_r), di],
        y=[q, qd, i],
    )
    return System(name, parameters=tab.parameters, continuous=cont,
                  metadata={"equations": {"drive": _EQUATIONS[:3]}})  # fmt: skip


def servo_loop(
    drive: DCDrive,
    J_load: float,
    gains: CascadeGains,
    *,
    Ts: float | None = None,
    b_load: float = 0.0,
    position_integral: bool = False,
    name: str = "servo_loop",
) -> System:
    """One joint under its cascade: drive + rigid load ``J_load`` (+ viscous ``b_load``).

    External inputs ``q_ref``, ``qd_ref``, ``tau_ff``; plant states ``q``, ``qd``, ``i``
    measured as ``q_meas``, ``qd_meas``, ``i_meas``; the controller's output ``u`` (V).
    With ``Ts`` the controller is a discrete partition, otherwise the whole loop is one
    continuous partition.
    """
    tab = ParameterTable()
    d = drive.symbols(tab, "j")
    g = gains.symbols(tab, "j")
    J_l = tab.add(Parameter("J_load", J_load, "kg.m2", "load inertia at the joint"))
    b_l = tab.add(Parameter("b_load", b_load, "N.m.s/rad", "load viscous damping"))
    q, qd, i = ca.SX.sym("q"), ca.SX.sym("qd"), ca.SX.sym("i")
    u = ca.SX.sym("u")
    n_int = 3 if position_integral else 2
    xi = [ca.SX.sym(nm) for nm in ("I_v", "I_i", "I_p")[:n_int]]
    q_ref, qd_ref, tau_ff = ca.SX.sym("q_ref"), ca.SX.sym("qd_ref"), ca.SX.sym("tau_ff")
    tau, J_r, di = drive_dynamics(qd, i, u, d)
    qdd = (tau - b_l * qd) / (J_l + J_r)
    u_c, rates, _ = cascade_law(
        q_ref=q_ref,
        qd_ref=qd_ref,
        tau_ff=tau_ff,
        q=q,
        qd=qd,
        i=i,
        integrators=xi,
        gains=g,
        drive=d,
    )
    p = tab.vector
    states, measured = _joint_signals()
    int_states = [Signal(s.name(), description="cascade integrator") for s in xi]
    refs = [Signal("q_ref", "rad"), Signal("qd_ref", "rad/s"), Signal("tau_ff", "N.m")]
    u_sig = Signal("u", "V", min=-drive.u_max, max=drive.u_max, safe=0.0)
    meta = {"equations": {"servo loop": _EQUATIONS}}
    if Ts is None:
        u_cl = ca.substitute(ca.vertcat(qd, qdd, di), u, u_c)
        cont = Continuous.from_sx(
            states=states + int_states,
            inputs=refs,
            outputs=measured + [u_sig],
            x=[q, qd, i, *xi],
            u=[q_ref, qd_ref, tau_ff],
            p=p,
            xdot=[u_cl, *rates],
            y=[q, qd, i, u_c],
        )
        return System(name, parameters=tab.parameters, continuous=cont, metadata=meta)
    cont = Continuous.from_sx(
        states=states,
        inputs=[u_sig],
        outputs=measured,
        x=[q, qd, i],
        u=u,
        p=p,
        xdot=[qd, qdd, di],
        y=[q, qd, i],
    )
    disc = Discrete.from_sx(
        Ts=Ts,
        states=int_states,
        inputs=refs + measured,
        outputs=[u_sig],
        z=xi,
        u=[q_ref, qd_ref, tau_ff, q, qd, i],
        p=p,
        z_next=[x + Ts * r for x, r in zip(xi, rates)],
        y=u_c,
    )
    return System(name, parameters=tab.parameters, continuous=cont, discrete=disc, metadata=meta)
