"""Computed torque: nonlinear decoupling in joint space (docs/THEORY.md §9).

Centralized part with the nominal model ``H^, h^``: ``tau = H^(q) u + h^(q, q')``;
decentralized part per joint ``u = q''_d + K_D e' + K_P e (+ K_I int e)``,
``e = q_d - q``.  With exact parameters the error obeys the linear, decoupled
``e'' + K_D e' + K_P e (+ K_I int e) = 0``, whose polynomial the gains place.  With only
nominal parameters ``H q'' + h = H^ u + h^`` gives (THEORY.md eq. 9.2a)
``q'' = H^-1 (h^ - h) + H^-1 H^ u``: the loop is only approximately decoupled, and the
error obeys ``e'' + K_D e' + K_P e (+ K_I int e) = H^-1 ((H - H^) u + h - h^)``.

:func:`computed_torque_loop` closes the loop on a :class:`RobotArm`'s plant, continuous
or with a discrete controller (period ``Ts``); the nominal model differs from the plant
by its payload estimate ``payload_hat`` (the plant's ``payload`` is uncertain).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from mbd.events import hybrid_continuous
from mbd.models.robots.base_parameters import apply_map
from mbd.models.robots.newton_euler import Payload
from mbd.system import Continuous, Discrete, ModelError, Parameter, Signal, System

__all__ = [
    "computed_torque",
    "computed_torque_loop",
    "mismatched_model_acceleration",
    "error_residual",
    "gains_from_poles",
    "pd_gains",
    "pid_gains",
    "rigid_body_terms",
]


def gains_from_poles(poles: Sequence[complex]) -> tuple[float, ...]:
    """Gains ``(K_D, K_P)`` or ``(K_D, K_P, K_I)`` that give the error these poles.

    Two poles: ``s^2 + K_D s + K_P``; three: ``s^3 + K_D s^2 + K_P s + K_I``.
    """
    poles = np.asarray(poles, dtype=complex)
    if poles.size not in (2, 3):
        raise ModelError(f"computed torque: need 2 (PD) or 3 (PID) poles, got {poles.size}")
    if np.any(poles.real >= 0):
        raise ModelError(f"computed torque: poles {poles} are not all in the left half plane")
    c = np.poly(poles)
    if np.max(np.abs(c.imag)) > 1e-9 * np.max(np.abs(c)):
        raise ModelError(f"computed torque: poles {poles} are not in conjugate pairs")
    return tuple(float(v) for v in c.real[1:])


def pd_gains(omega: float, zeta: float) -> tuple[float, float]:
    """``(K_D, K_P) = (2 zeta omega, omega^2)`` for ``s^2 + 2 zeta omega s + omega^2``."""
    return 2 * zeta * omega, omega**2


def pid_gains(omega: float, zeta: float, alpha: float = 1.0) -> tuple[float, float, float]:
    """Gains for ``(s + alpha omega)(s^2 + 2 zeta omega s + omega^2)``."""
    return (alpha + 2 * zeta) * omega, (1 + 2 * alpha * zeta) * omega**2, alpha * omega**3


def rigid_body_terms(
    arm: Any,
    q: Any,
    qd: Any,
    payload: Any = 0.0,
    inertials: Any = None,
) -> tuple[ca.SX, ca.SX]:
    """``H(q)`` and ``h(q, q')`` of ``arm`` with a point payload (number or SX) at the tool.

    ``inertials``: the links' standard inertial parameters (numbers or symbols), see
    :meth:`~mbd.models.robots.arm.RobotArm.symbolic_dynamics`.
    """
    pl = Payload(payload, arm.tool[:3, 3])
    H = arm.symbolic_mass_matrix(q, payload=pl, inertials=inertials)
    h = arm.symbolic_dynamics(q, qd, ca.SX.zeros(arm.n), payload=pl, inertials=inertials)
    return H, h


def computed_torque(
    H_hat: Any,
    h_hat: Any,
    qdd_ref: Any,
    e: Any,
    ed: Any,
    K_D: Any,
    K_P: Any,
    e_int: Any = None,
    K_I: Any = None,
) -> Any:
    """``tau = H^ u + h^`` with ``u = q''_d + K_D e' + K_P e (+ K_I int e)`` (elementwise gains)."""
    u = qdd_ref + K_D * ed + K_P * e
    if e_int is not None:
        u = u + K_I * e_int
    return ca.mtimes(H_hat, u) + h_hat


def mismatched_model_acceleration(H: Any, h: Any, H_hat: Any, h_hat: Any, u: Any) -> np.ndarray:
    """``q'' = H^-1 (h^ - h) + H^-1 H^ u``: the plant ``H, h`` under the nominal ``H^, h^``.

    docs/THEORY.md eq. 9.2a.
    """
    H = np.asarray(H, dtype=float)
    return np.linalg.solve(H, np.asarray(h_hat, float) - np.asarray(h, float)) + np.linalg.solve(
        H, np.asarray(H_hat, float) @ np.asarray(u, float)
    )


def error_residual(H: Any, h: Any, H_hat: Any, h_hat: Any, u: Any) -> np.ndarray:
    """What mismatch leaves in ``e'' + K_D e' + K_P e (+ K_I int e)``: ``H^-1((H-H^)u + h-h^)``."""
    H = np.asarray(H, dtype=float)
    rhs = (H - np.asarray(H_hat, float)) @ np.asarray(u, float) + np.asarray(h, float)
    return np.linalg.solve(H, rhs - np.asarray(h_hat, float))


def computed_torque_loop(
    arm: Any,
    *,
    omega: float | Sequence[float],
    zeta: float | Sequence[float] = 1.0,
    alpha: float | Sequence[float] | None = None,
    Ts: float | None = None,
    payload: float = 0.0,
    payload_hat: float | None = None,
    tau_max: Sequence[float] | None = None,
    stimuli: dict | None = None,
    q0: Sequence[float] | None = None,
    name: str | None = None,
    description: str = "",
    input_ranges: Mapping[str, tuple[float, float]] | None = None,
    stiction: bool = False,
) -> System:
    """The arm's plant under computed torque.

    Parameters
    ----------
    arm:
        A :class:`~mbd.models.robots.arm.RobotArm`; its ``plant()`` is the plant.
    omega, zeta, alpha:
        Desired error polynomial per joint (scalars apply to all):
        ``s^2 + 2 zeta omega s + omega^2`` (PD), or with ``alpha`` (PID)
        ``(s + alpha omega)(s^2 + 2 zeta omega s + omega^2)``.
    Ts:
        Controller period [s]: a discrete controller partition; ``None``: one continuous
        partition (the exact-decoupling reference).
    payload, payload_hat:
        The plant's payload mass and the controller's estimate (default: equal).
    tau_max:
        Actuator limits per joint: the controller saturates ``tau`` at ``+-tau_max`` and
        the outputs carry them as ``min``/``max``.
    stimuli:
        Default reference stimuli for ``System.metadata["stimuli"]``.
    q0:
        Initial joint positions (the plant's state start values; default 0).
    input_ranges:
        ``(min, max)`` of controller inputs by name (references and measurements), which
        the controller's guard clamps to (:mod:`mbd.guard`); say where each comes from.
    stiction:
        The plant's joints stick (:func:`~mbd.models.robots.stiction.stiction_plant`: the
        arm's friction with stuck and sliding modes, as state events; needs ``Ts``).  The
        controller is the same; the plant also outputs each joint's friction
        ``friction_q{i}``, which the controller does not read.

    Signals: references ``q{i}_ref, qd{i}_ref, qdd{i}_ref``; plant states ``q{i}``,
    ``qd{i}`` and their measurements ``q{i}_meas``, ``qd{i}_meas``; controller outputs
    ``tau{i}`` (safe value 0).  Gains ``Kp_q{i}``, ``Kd_q{i}`` (``Ki_q{i}``) and
    ``payload_hat`` are tunable parameters.  The nominal model's link inertials are the
    constant parameters ``XX_q{i}_hat .. M_q{i}_hat`` (the standard inertial parameters of
    :mod:`~mbd.models.robots.inertials`, valued from the arm), folded into generated code
    unless declared tunable (``System.with_tunable``, ``mbd codegen --tunable``).
    """
    n = arm.n
    names = arm.joint_names
    if stiction:
        if Ts is None:
            raise ModelError(
                f"computed torque on the {arm.name} with stiction: the plant has events, so "
                "the controller must be sampled; give Ts"
            )
        from mbd.models.robots.stiction import stiction_plant

        plant = stiction_plant(arm)
    else:
        plant = arm.plant()
    om, ze = np.broadcast_to(omega, (n,)), np.broadcast_to(zeta, (n,))
    integral = alpha is not None
    al = np.broadcast_to(alpha if integral else 0.0, (n,))
    plant = plant.with_parameters(payload=payload)
    params = list(plant.parameters)
    gains = {}
    for j, k in enumerate(names):
        g = pid_gains(om[j], ze[j], al[j]) if integral else pd_gains(om[j], ze[j])
        gains[k] = g
        params += [
            Parameter(f"Kd_{k}", g[0], "1/s", f"joint {k}: derivative gain"),
            Parameter(f"Kp_{k}", g[1], "1/s2", f"joint {k}: proportional gain"),
        ]
        if integral:
            params.append(Parameter(f"Ki_{k}", g[2], "1/s3", f"joint {k}: integral gain"))
    params.append(
        Parameter(
            "payload_hat",
            payload if payload_hat is None else payload_hat,
            "kg",
            "payload mass assumed by the controller's nominal model",
        )
    )
    inertials_hat = arm.inertial_parameters(suffix="_hat")
    params += inertials_hat
    p = ca.vertcat(*(ca.SX.sym(par.name) for par in params))
    pidx = {par.name: i for i, par in enumerate(params)}

    def P(name: str) -> ca.SX:
        return p[pidx[name]]

    np_plant = len(plant.parameters)
    K_D = ca.vertcat(*(P(f"Kd_{k}") for k in names))
    K_P = ca.vertcat(*(P(f"Kp_{k}") for k in names))
    K_I = ca.vertcat(*(P(f"Ki_{k}") for k in names)) if integral else None

    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    q_ref, qd_ref, qdd_ref = (ca.SX.sym(s, n) for s in ("q_ref", "qd_ref", "qdd_ref"))
    e_int = ca.SX.sym("e_int", n) if integral else ca.SX(0, 1)
    # regrouped as symbols, so that constant nominal data fold to base parameters in code
    nominal = apply_map(arm.base_map, [P(par.name) for par in inertials_hat])
    H_hat, h_hat = rigid_body_terms(arm, q, qd, P("payload_hat"), nominal)
    tau = computed_torque(
        H_hat,
        h_hat,
        qdd_ref,
        q_ref - q,
        qd_ref - qd,
        K_D,
        K_P,
        e_int if integral else None,
        K_I,
    )
    eunits = [link.effort_unit for link in arm.links]
    units = [link.unit for link in arm.links]
    if tau_max is not None:
        lim = np.asarray(tau_max, dtype=float)
        tau = ca.fmin(ca.fmax(tau, -lim), lim)
    tau_sig = [
        Signal(
            f"tau{j + 1}",
            eunits[j],
            description=f"joint {k} drive force/torque command",
            min=None if tau_max is None else -float(tau_max[j]),
            max=None if tau_max is None else float(tau_max[j]),
            safe=0.0,
        )
        for j, k in enumerate(names)
    ]
    ranges = dict(input_ranges or {})

    def ranged(name: str) -> dict[str, float]:
        lo, hi = ranges.get(name, (None, None))
        return {"min": lo, "max": hi}

    refs = []
    for pre, suffix, desc in (("q", "", "position"), ("qd", "/s", "velocity"), ("qdd", "/s2", "")):
        refs += [
            Signal(f"{pre}{j + 1}_ref", f"{units[j]}{suffix}", description=f"joint {k} "
                   f"{desc or 'acceleration'} reference", **ranged(f"{pre}{j + 1}_ref"))
            for j, k in enumerate(names)
        ]  # fmt: skip
    int_states = [
        Signal(f"e_int{j + 1}", f"{units[j]}.s", description=f"joint {k} error integral")
        for j, k in enumerate(names)
    ][: n if integral else 0]
    cp = plant.continuous
    if q0 is not None:
        start = dict(zip(names, np.asarray(q0, dtype=float)))
        cp = replace(
            cp, states=tuple(replace(s, start=start.get(s.name, s.start)) for s in cp.states)
        )
    # the plant's states are measured; its other outputs (friction) keep their names
    measured = [
        Signal(
            f"{sig.name}_meas",
            sig.unit,
            description=f"measured {sig.description}",
            **ranged(f"{sig.name}_meas"),
        )
        for sig in cp.outputs
        if sig.name in cp.state_names
    ]
    plant_outputs = measured + [sig for sig in cp.outputs if sig.name not in cp.state_names]
    unknown = sorted(set(ranges) - {s.name for s in (*refs, *measured)})
    if unknown:
        raise ModelError(f"computed torque: input_ranges names no controller input {unknown}")
    meta = dict(plant.metadata)
    meta["equations"] = {"computed torque": [__doc__.split("\n\n")[1].replace("\n", " ")]}
    if stimuli:
        meta["stimuli"] = stimuli
    sys_name = name or f"{arm.name}_computed_torque"
    ref_vec = ca.vertcat(q_ref, qd_ref, qdd_ref)
    if Ts is None:
        x = ca.vertcat(q, qd)
        xdot = ca.vertcat(cp.f(x, tau, p[:np_plant]), (q_ref - q) if integral else ca.SX(0, 1))
        cont = Continuous.from_sx(
            states=list(cp.states) + int_states,
            inputs=refs,
            outputs=measured + tau_sig,
            x=ca.vertcat(x, e_int),
            u=ref_vec,
            p=p,
            xdot=xdot,
            y=ca.vertcat(cp.g(x, tau, p[:np_plant]), tau),
        )
        return System(sys_name, parameters=params, continuous=cont, description=description,
                      metadata=meta)  # fmt: skip
    xs, us, pp = ca.SX.sym("x", len(cp.states)), ca.SX.sym("tau", n), p[:np_plant]
    # the plant's partition as it was, on the loop's parameter vector and measured outputs
    plant_part = dict(states=cp.states, inputs=cp.inputs, outputs=plant_outputs, x=xs, u=us, p=p)
    if cp.has_events:
        ev, m, t = cp.events, ca.SX.sym("m", len(cp.events.modes)), ca.SX.sym("t")
        cont = hybrid_continuous(
            **plant_part,
            modes=ev.modes,
            indicators=ev.indicators,
            time_events=ev.time_events,
            m=m,
            t=t,
            xdot=cp.f(xs, us, pp, m),
            y=cp.g(xs, us, pp, m),
            zc=ev.zc(xs, us, pp, m, t),
            m_next=ev.h(xs, us, pp, m, t),
            x_next=ev.r(xs, us, pp, m, t),
        )
        meta["equations"] = {**plant.metadata.equations, **meta["equations"]}
    else:
        cont = Continuous.from_sx(**plant_part, xdot=cp.f(xs, us, pp), y=cp.g(xs, us, pp))
    disc = Discrete.from_sx(
        Ts=Ts,
        states=int_states,
        inputs=refs + measured,
        outputs=tau_sig,
        z=e_int,
        u=ca.vertcat(ref_vec, q, qd),
        p=p,
        z_next=(e_int + Ts * (q_ref - q)) if integral else ca.SX(0, 1),
        y=tau,
    )
    return System(sys_name, parameters=params, continuous=cont, discrete=disc,
                  description=description, metadata=meta)  # fmt: skip
