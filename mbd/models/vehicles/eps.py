"""``eps`` and ``eps_lane_keeping``: electric power steering with its controllers.

Theory and sources: docs/THEORY.md §12.5.

The mechanics are components of the modeling core
(:mod:`mbd.models.vehicles.eps_components`), flattened to the plant partition.  The
data follow the EPAS model of M. Parmar and J. Y. Hung, "A sensorless optimal control
system for an automotive electric power assist steering system", IEEE Trans.
Industrial Electronics 51(2):290-298, 2004: steering wheel and column
``J = 0.04 kg m^2``, ``B = 0.36 N m s/rad``, torsion bar ``115 N m/rad``, motor rotor
``J_m = 4.5e-4 kg m^2``, ``B_m = 3.2e-3 N m s/rad``, gear ratio 13.5, rack
``M_r = 32 kg``, ``B_r = 3820 N s/m``, tyre centring ``K_r = 43 kN/m``, pinion radius
7 mm (values as used in public re-implementations of that model; not re-checked
against the paper's table).  Their double-pinion layout with equal pinion radii and a
rigid motor shaft is mechanically the same as a column EPS with a rigid intermediate
shaft, which is what the components build.  The torque constant (0.05 N m/A), the
current-loop time constant (1 ms), the current limit (80 A), the steering arm
(0.105 m, steering ratio 15) and the trail (3 cm) are this library's assumptions.

Controllers (sampled every ``Ts``, default 1 ms; pure functions of ``(z, u, p)``):

``assist``
    Torque assist from the boost curve (:func:`boost_curve`): the column receives
    ``T_a = sat(K_0 / (1 + v / v_0) dz(T_s, T_0), T_a_max)`` for the torsion-bar torque
    ``T_s`` (``dz`` is a dead zone), i.e. ``i_ref = T_a / (G K_t)``.
``driver_torque``
    Prescribed driver-side torque: on top of the boost assist the motor adds a PI
    correction that makes the torsion-bar torque follow ``T_ref`` while the driver
    holds the wheel (the driver is a hand impedance around a wheel angle).
``angle``
    Road-wheel-angle control for steer-by-wire: I-PD with the gains placed from the
    rack-side model ``M_eq delta'' + B_eq delta' + K_r delta = (G K_t / (r_p l_arm)) i``
    (``M_eq = M_r + J_m (G/r_p)^2``, ``B_eq = B_r + B_m (G/r_p)^2``) for the closed-loop
    polynomial ``(s + w)(s^2 + 2 zeta w s + w^2)``, ``w = 2 pi f_n``.

``eps_lane_keeping`` closes the loop with ``car``: the front tyre force loads the rack
through the trail, lane keeping steers on a look-ahead error with curvature feedforward,
and an additional steering angle ``k_yaw (r_ref - r)`` stabilises the yaw rate
(``r_ref`` from the steady-state yaw gain of the commanded angle).

Ranges of the controllers' inputs (the guard clamps to them, :mod:`mbd.guard`):

- torsion-bar torque ``T_sensor`` and ``T_ref``: +-:data:`T_SENSOR_MAX` = 10 N m, the
  torque sensor's range, which this library assumes at the torsion bar's twist stop
  (about +-5 deg at 115 N m/rad);
- vehicle ``speed``: [0, 70] m/s (:data:`SPEED_RANGE`), a speed magnitude (from the
  wheel speeds) up to above a passenger car's top speed; the boost curve is defined for
  ``v > -v_0`` only;
- road-wheel angles ``delta``, ``delta_ref``: +-:data:`DELTA_LOCK` = 0.7 rad, the
  steering lock this library assumes (about 3.3 hand-wheel turns lock to lock at the
  steering ratio 15);
- road-wheel rate ``delta_rate``: +-:data:`DELTA_RATE_MAX` = 10 rad/s.  The rack is
  driven by at most the motor's peak force ``I_MAX K_t G / r_p`` = 7.7 kN, the tyre's
  aligning load ``t_trail mu m g (l_r/l) / l_arm`` = 2.6 kN (``mu`` <= 1) and the
  centring spring at the lock ``K_r l_arm DELTA_LOCK`` = 3.2 kN, against its viscous
  damping ``B_r + B_m (G/r_p)^2`` = 15.7 kN s/m: it moves at most 0.86 m/s, 8.2 rad/s
  at the road wheels (without the column; the steer-by-wire modes, which take it);
- lane keeping: the car's ``lateral_offset`` +-5 m (a lane camera's view, this
  library's assumption) and ``heading_error`` +-pi/2 (beyond, the car no longer faces
  along the lane); ``yaw_rate`` +-2 rad/s, above the largest cornering yaw rate
  ``min(mu g / v, v tan(DELTA_LOCK) / l) <= sqrt(mu g tan(DELTA_LOCK) / l)`` = 1.76 rad/s
  (``mu`` <= 1); lane curvature ``kappa`` within ``tan(DELTA_LOCK) / l`` = 0.31 1/m, the
  tightest curve the car can follow.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from mbd.models.flatten import flatten
from mbd.models.vehicles.car import car
from mbd.models.vehicles.eps_components import EPSMechanics
from mbd.system import Continuous, Discrete, ModelError, Parameter, Signal, System

__all__ = [
    "EPS_MODES",
    "UnknownEPSMode",
    "angle_gains",
    "boost_curve",
    "eps",
    "eps_lane_keeping",
    "eps_plant",
]

EPS_MODES = ("assist", "driver_torque", "angle")
I_MAX = 80.0
#: Input ranges of the controllers (derivations in the module docstring).
T_SENSOR_MAX = 10.0  # N m, torque sensor
SPEED_RANGE = (0.0, 70.0)  # m/s
DELTA_LOCK = 0.7  # rad, steering lock
DELTA_RATE_MAX = 10.0  # rad/s
LATERAL_OFFSET_MAX = 5.0  # m
YAW_RATE_MAX = 2.0  # rad/s


def _range(lim: float) -> dict[str, float]:
    return {"min": -lim, "max": lim}


def _speed_input() -> Signal:
    lo, hi = SPEED_RANGE
    return Signal("speed", "m/s", start=10.0, description="vehicle speed", min=lo, max=hi)


def _torque_input(name: str, description: str) -> Signal:
    return Signal(name, "N.m", description=description, **_range(T_SENSOR_MAX))


def _angle_inputs(reference: bool = True) -> list[Signal]:
    sigs = [
        Signal("delta", "rad", description="road-wheel angle", **_range(DELTA_LOCK)),
        Signal("delta_rate", "rad/s", description="road-wheel rate", **_range(DELTA_RATE_MAX)),
    ]
    if reference:
        ref = Signal(
            "delta_ref", "rad", description="road-wheel angle command", **_range(DELTA_LOCK)
        )
        sigs.insert(0, ref)
    return sigs


def _wheelbase(vehicle: System) -> float:
    return float(vehicle.parameter("l_f").value + vehicle.parameter("l_r").value)


class UnknownEPSMode(ModelError, LookupError):
    """An EPS controller mode that does not exist."""


def boost_curve(T_s: Any, v: Any, K_0: Any, v_0: Any, T_0: Any, T_max: Any) -> Any:
    """Assist torque at the column [N m] for torsion-bar torque ``T_s`` at speed ``v``.

    ``sat(K_0 / (1 + v/v_0) sign(T_s) max(|T_s| - T_0, 0), -T_max, T_max)``: no assist in
    the dead zone ``|T_s| < T_0``, a gain that falls with speed, a torque limit.
    """
    dz = ca.sign(T_s) * ca.fmax(ca.fabs(T_s) - T_0, 0)
    return ca.fmin(ca.fmax(K_0 / (1 + v / v_0) * dz, -T_max), T_max)


def eps_plant(steer_by_wire: bool = False, driver: str = "torque") -> System:
    """The flattened EPS mechanics (continuous partition only).

    ``driver="torque"``: input ``T_driver``.  ``driver="hand"``: the driver holds the
    wheel with a hand impedance ``T = K_h (theta_hand - theta_sw) - B_h theta_sw'``
    around the input ``theta_hand``.
    """
    if driver not in ("torque", "hand"):
        raise ModelError(f"eps: driver model '{driver}' is unknown; use 'torque' or 'hand'")
    name = "eps_sbw_plant" if steer_by_wire else "eps_plant"
    plant = flatten(EPSMechanics(steer_by_wire=steer_by_wire), name)
    if driver == "torque":
        return plant
    return _hand_driver(plant)


def _hand_driver(plant: System) -> System:
    """Replace input ``T_driver`` by a hand impedance around ``theta_hand``."""
    extra = [
        Parameter("K_hand", 20.0, "N.m/rad", "driver arm stiffness"),
        Parameter("B_hand", 1.0, "N.m.s/rad", "driver arm damping"),
    ]
    params = list(plant.parameters) + extra
    p = ca.SX.sym("p", len(params))
    c = plant.continuous
    x = ca.SX.sym("x", len(c.states))
    u = ca.SX.sym("u", len(c.inputs))
    names = c.input_names
    i_T = names.index("T_driver")
    k = plant.parameter_names
    th, w = x[c.state_names.index("wheel_phi")], x[c.state_names.index("wheel_w")]
    T = p[len(k)] * (u[i_T] - th) - p[len(k) + 1] * w
    u_inner = ca.vertcat(*[T if i == i_T else u[i] for i in range(len(names))])
    pp = p[: len(k)]
    inputs = [
        Signal("theta_hand", "rad", description="steering-wheel angle the driver holds")
        if s.name == "T_driver"
        else s
        for s in c.inputs
    ]
    outs = list(c.outputs) + [Signal("T_hand", "N.m", description="driver hand torque")]
    part = Continuous.from_sx(
        states=c.states,
        inputs=inputs,
        outputs=outs,
        x=x,
        u=u,
        p=p,
        xdot=c.f(x, u_inner, pp),
        y=ca.vertcat(c.g(x, u_inner, pp), T),
    )
    return System(plant.name, parameters=params, continuous=part, metadata=plant.metadata)


def _rack_model(pv: dict[str, Any]) -> tuple[Any, Any, Any]:
    """``(a1, a0, b)`` of ``delta'' + a1 delta' + a0 delta = b i`` (rack-side model)."""
    G, r_p = pv["gear_ratio"], pv["pinion_r_p"]
    n2 = (G / r_p) ** 2
    M = pv["rack_m"] + pv["motor_J_m"] * n2
    B = pv["rack_damping_d"] + pv["motor_B_m"] * n2
    b = G * pv["motor_K_t"] / (r_p * pv["linkage_l_arm"] * M)
    return B / M, pv["tyre_centring_c"] / M, b


def angle_gains(pv: dict[str, Any], f_n: Any, zeta: Any) -> tuple[Any, Any, Any]:
    """I-PD gains ``(k_p, k_i, k_d)`` [A/rad, A/(rad s), A s/rad] placing
    ``(s + w)(s^2 + 2 zeta w s + w^2)``, ``w = 2 pi f_n``, on the rack-side model.
    """
    a1, a0, b = _rack_model(pv)
    w = 2 * math.pi * f_n
    c2, c1, c0 = 2 * zeta * w + w, w**2 + 2 * zeta * w**2, w**3
    return (c1 - a0) / b, c0 / b, (c2 - a1) / b


def _sat(x: Any, lim: Any) -> Any:
    return ca.fmin(ca.fmax(x, -lim), lim)


def _current_output() -> Signal:
    return Signal(
        "i_ref", "A", description="assist motor current command", min=-I_MAX, max=I_MAX, safe=0.0
    )


BOOST_PARAMS = [
    Parameter("K_0", 4.0, "", "boost gain at standstill"),
    Parameter("v_0", 15.0, "m/s", "speed at which the boost gain halves"),
    Parameter("T_0", 0.3, "N.m", "dead zone of the boost curve"),
    Parameter("T_a_max", 30.0, "N.m", "assist torque limit at the column"),
]


def _pvec(params: Sequence[Parameter]) -> tuple[ca.SX, dict[str, Any]]:
    p = ca.SX.sym("p", len(params))
    return p, {q.name: p[i] for i, q in enumerate(params)}


def _assist_controller(Ts: float, p: ca.SX, pv: dict[str, Any], torque_loop: bool) -> Discrete:
    GK = pv["gear_ratio"] * pv["motor_K_t"]
    if not torque_loop:
        u = ca.SX.sym("u", 2)
        T_s, v = u[0], u[1]
        T_a = boost_curve(T_s, v, pv["K_0"], pv["v_0"], pv["T_0"], pv["T_a_max"])
        i = _sat(T_a / GK, I_MAX)
        return Discrete.from_sx(
            Ts=Ts,
            states=[],
            inputs=[_torque_input("T_sensor", "torsion-bar torque"), _speed_input()],
            outputs=[_current_output(), Signal("T_assist", "N.m", description="boost torque")],
            z=None,
            u=u,
            p=p,
            z_next=None,
            y=ca.vertcat(i, T_a),
        )
    z = ca.SX.sym("z", 1)
    u = ca.SX.sym("u", 3)
    T_s, v, T_ref = u[0], u[1], u[2]
    T_a = boost_curve(T_s, v, pv["K_0"], pv["v_0"], pv["T_0"], pv["T_a_max"])
    e = T_s - T_ref
    T_cmd = T_a + pv["K_pt"] * e + pv["K_it"] * z[0]
    i_raw = T_cmd / GK
    i = _sat(i_raw, I_MAX)
    # clamping anti-windup: hold the integrator while saturated in the error's direction
    hold = ca.logic_and(ca.fabs(i_raw) >= I_MAX, ca.sign(e) == ca.sign(i_raw))
    z_next = ca.if_else(hold, z[0], z[0] + Ts * e)
    return Discrete.from_sx(
        Ts=Ts,
        states=[Signal("T_int", "N.m.s", description="integral of the torque error")],
        inputs=[
            _torque_input("T_sensor", "torsion-bar torque"),
            _speed_input(),
            _torque_input("T_ref", "prescribed torsion-bar torque"),
        ],
        outputs=[_current_output(), Signal("T_assist", "N.m", description="column torque cmd")],
        z=z,
        u=u,
        p=p,
        z_next=z_next,
        y=ca.vertcat(i, T_cmd),
    )


ANGLE_PARAMS = [
    Parameter("f_n", 6.0, "Hz", "angle-loop design natural frequency"),
    Parameter("zeta_n", 0.8, "", "angle-loop design damping"),
]


def _angle_law(Ts: float, pv: dict[str, Any], z: Any, delta_ref: Any, delta: Any, rate: Any):
    kp, ki, kd = angle_gains(pv, pv["f_n"], pv["zeta_n"])
    e = delta_ref - delta
    i_raw = ki * z - kp * delta - kd * rate
    i = _sat(i_raw, I_MAX)
    hold = ca.logic_and(ca.fabs(i_raw) >= I_MAX, ca.sign(e) == ca.sign(i_raw))
    return i, ca.if_else(hold, z, z + Ts * e)


def _angle_controller(Ts: float, p: ca.SX, pv: dict[str, Any]) -> Discrete:
    z = ca.SX.sym("z", 1)
    u = ca.SX.sym("u", 3)
    i, z_next = _angle_law(Ts, pv, z[0], u[0], u[1], u[2])
    return Discrete.from_sx(
        Ts=Ts,
        states=[Signal("delta_int", "rad.s", description="integral of the angle error")],
        inputs=_angle_inputs(),
        outputs=[_current_output()],
        z=z,
        u=u,
        p=p,
        z_next=z_next,
        y=i,
    )


def _reparametrise(part: Continuous, p_all: ca.SX, idx: Sequence[int]) -> Continuous:
    """The same partition reading its parameters at positions ``idx`` of ``p_all``."""
    x = ca.SX.sym("x", len(part.states))
    u = ca.SX.sym("u", len(part.inputs))
    pp = ca.vertcat(*[p_all[i] for i in idx])
    return Continuous.from_sx(
        states=part.states,
        inputs=part.inputs,
        outputs=part.outputs,
        x=x,
        u=u,
        p=p_all,
        xdot=part.f(x, u, pp),
        y=part.g(x, u, pp),
    )


def _stimuli(mode: str) -> dict[str, dict[str, list[float]]]:
    t = [float(a) for a in np.linspace(0.0, 10.0, 1001)]
    if mode == "angle":
        ref = [0.0 if a < 0.5 else (0.02 if a < 5.0 else -0.02) for a in t]
        return {"delta_ref": {"t": t, "value": ref}}
    torque = [3.0 * math.sin(2 * math.pi * 0.25 * a) for a in t]
    if mode == "assist":
        return {"T_driver": {"t": t, "value": torque}}
    hand = [0.3 * min(a / 2.0, 1.0) for a in t]
    return {"theta_hand": {"t": t, "value": hand}, "T_ref": {"t": t, "value": [1.5] * len(t)}}


CONTROL_LAWS = {
    "assist": [
        "T_assist = sat(K_0/(1 + speed/v_0) sign(T_sensor) max(|T_sensor| - T_0, 0), T_a_max)",
        "i_ref = sat(T_assist/(gear_ratio motor_K_t), 80 A)",
    ],
    "driver_torque": [
        "e = T_sensor - T_ref,  T_int+ = T_int + Ts e (held while saturated)",
        "T_assist = boost(T_sensor, speed) + K_pt e + K_it T_int",
        "i_ref = sat(T_assist/(gear_ratio motor_K_t), 80 A)",
    ],
    "angle": [
        "(k_p, k_i, k_d) placing (s + w)(s^2 + 2 zeta_n w s + w^2), w = 2 pi f_n",
        "delta_int+ = delta_int + Ts (delta_ref - delta) (held while saturated)",
        "i_ref = sat(k_i delta_int - k_p delta - k_d delta_rate, 80 A)",
    ],
}


def eps(mode: str = "assist", Ts: float = 1e-3) -> System:
    """Electric power steering with the controller ``mode`` (see the module docstring).

    ``assist``: column EPS, inputs ``T_driver``, ``F_yf``, ``speed``.
    ``driver_torque``: column EPS held by the driver's hand, inputs ``theta_hand``,
    ``T_ref``, ``F_yf``, ``speed``.  ``angle``: steer-by-wire, inputs ``delta_ref``,
    ``T_driver`` (on the disconnected wheel), ``F_yf``.
    """
    if mode not in EPS_MODES:
        raise UnknownEPSMode(f"eps: mode '{mode}' is unknown; choose one of {', '.join(EPS_MODES)}")
    plant = eps_plant(
        steer_by_wire=mode == "angle", driver="hand" if mode == "driver_torque" else "torque"
    )
    if mode == "angle":
        extra = ANGLE_PARAMS
    elif mode == "assist":
        extra = BOOST_PARAMS
    else:
        extra = BOOST_PARAMS + [
            Parameter("K_pt", 2.0, "", "torque-loop proportional gain"),
            Parameter("K_it", 20.0, "1/s", "torque-loop integral gain"),
        ]
    params = list(plant.parameters) + list(extra)
    p, pv = _pvec(params)
    cont = _reparametrise(plant.continuous, p, range(len(plant.parameters)))
    if mode == "angle":
        ctrl = _angle_controller(Ts, p, pv)
    else:
        ctrl = _assist_controller(Ts, p, pv, torque_loop=mode == "driver_torque")
    return System(
        "eps",
        parameters=params,
        continuous=cont,
        discrete=ctrl,
        description=f"electric power steering (Parmar-Hung data), {mode} control, Ts = {Ts:g} s",
        metadata={
            "equations": {**plant.metadata.get("equations", {}), "discrete": CONTROL_LAWS[mode]},
            "stimuli": _stimuli(mode),
            "mode": mode,
            "source": "Parmar & Hung, IEEE Trans. Ind. Electron. 51(2), 2004",
        },
    )


LANE_PARAMS = [
    Parameter("k_la", 0.02, "rad/m", "lane keeping: steering per metre of look-ahead error"),
    Parameter("L_la", 15.0, "m", "lane keeping: look-ahead distance"),
    Parameter("k_yaw", 0.05, "s", "yaw stabilisation: additional angle per yaw-rate error"),
]


def eps_lane_keeping(speed: float = 20.0, tyre: str = "linear", Ts: float = 1e-3) -> System:
    """``car`` steered by a steer-by-wire EPS: lane keeping, yaw stabilisation, angle loop.

    Plant: the car's single-track dynamics and the EPS mechanics in one continuous
    partition (road-wheel angle to the car, front tyre force back to the rack).
    Controller (``Ts``): ``delta_cmd = -k_la (y + L_la psi) + (l + EG v^2) kappa``,
    ``delta_ref = delta_cmd + k_yaw (r_ref - r)`` with ``r_ref = v delta_cmd / (l + EG v^2)``,
    then the angle loop.  External inputs: lane curvature ``kappa``, driver torque
    ``T_driver`` (on the disconnected wheel).  The car starts 0.5 m off the lane centre.
    """
    vehicle = car(speed=speed, tyre=tyre)
    steering = eps_plant(steer_by_wire=True)
    params = list(vehicle.parameters) + list(steering.parameters) + ANGLE_PARAMS + LANE_PARAMS
    p, pv = _pvec(params)
    nv, ns = len(vehicle.parameters), len(steering.parameters)
    cv = _reparametrise(vehicle.continuous, p, range(nv))
    cs = _reparametrise(steering.continuous, p, range(nv, nv + ns))
    xv, xs = ca.SX.sym("xv", len(cv.states)), ca.SX.sym("xs", len(cs.states))
    kappa, T_drv, i_ref = ca.SX.sym("kappa"), ca.SX.sym("T_driver"), ca.SX.sym("i_ref")
    s_in = cs.input_names
    u_probe = ca.SX.sym("u_probe", len(s_in))
    delta = cs.g(xs, u_probe, p)[cs.output_names.index("delta")]
    if ca.depends_on(delta, u_probe):
        raise ModelError(
            "eps_lane_keeping: the EPS road-wheel angle depends on its inputs, which "
            "would close an algebraic loop with the car's tyre force"
        )
    yv = cv.g(xv, ca.vertcat(delta, kappa), p)
    F_yf = yv[cv.output_names.index("F_yf")]
    us = {"T_driver": T_drv, "i_ref": i_ref, "F_yf": F_yf}
    u_s = ca.vertcat(*[us[n] for n in s_in])
    x = ca.vertcat(xv, xs)
    u = ca.vertcat(kappa, T_drv, i_ref)
    xdot = ca.vertcat(cv.f(xv, ca.vertcat(delta, kappa), p), cs.f(xs, u_s, p))
    ys = cs.g(xs, u_s, p)
    start = {"y": 0.5}
    states = [
        Signal(s.name, s.unit, start.get(s.name, s.start), s.description) for s in cv.states
    ] + list(cs.states)
    plant = Continuous.from_sx(
        states=states,
        inputs=[
            Signal("kappa", "1/m", description="lane curvature"),
            Signal("T_driver", "N.m", description="driver torque on the hand wheel"),
            Signal("i_ref", "A"),
        ],
        outputs=list(cv.outputs) + list(cs.outputs),
        x=x,
        u=u,
        p=p,
        xdot=xdot,
        y=ca.vertcat(yv, ys),
    )
    # controller
    z = ca.SX.sym("z", 1)
    uc = ca.SX.sym("uc", 6)
    y_off, psi, r, kap, d, d_rate = (uc[i] for i in range(6))
    l = pv["l_f"] + pv["l_r"]
    eg = pv["m"] * (pv["l_r"] / pv["c_f"] - pv["l_f"] / pv["c_r"]) / l
    ss = l + eg * pv["v"] ** 2
    d_cmd = -pv["k_la"] * (y_off + pv["L_la"] * psi) + ss * kap
    r_ref = pv["v"] * d_cmd / ss
    d_ref = d_cmd + pv["k_yaw"] * (r_ref - r)
    i, z_next = _angle_law(Ts, pv, z[0], d_ref, d, d_rate)
    ctrl = Discrete.from_sx(
        Ts=Ts,
        states=[Signal("delta_int", "rad.s", description="integral of the angle error")],
        inputs=[
            Signal("lateral_offset", "m", **_range(LATERAL_OFFSET_MAX)),
            Signal("heading_error", "rad", **_range(math.pi / 2)),
            Signal("yaw_rate", "rad/s", **_range(YAW_RATE_MAX)),
            Signal("kappa", "1/m", **_range(math.tan(DELTA_LOCK) / _wheelbase(vehicle))),
            *_angle_inputs(reference=False),
        ],
        outputs=[
            _current_output(),
            Signal("delta_ref", "rad", description="road-wheel angle command"),
            Signal("delta_yaw", "rad", description="additional angle for yaw stabilisation"),
        ],
        z=z,
        u=uc,
        p=p,
        z_next=z_next,
        y=ca.vertcat(i, d_ref, d_ref - d_cmd),
    )
    t = [float(a) for a in np.linspace(0.0, 30.0, 301)]
    kap_t = [0.0 if a < 10.0 else 1.0 / 250.0 for a in t]
    return System(
        "eps_lane_keeping",
        parameters=params,
        continuous=plant,
        discrete=ctrl,
        description=f"car with steer-by-wire EPS: lane keeping and yaw stabilisation "
        f"({tyre} tyres, {speed:g} m/s)",
        metadata={
            "equations": {
                "continuous": [
                    "car: single-track model with delta = EPS road-wheel angle",
                    "EPS: steer-by-wire mechanics with F_yf = car front axle force",
                ],
                "discrete": [
                    "delta_cmd = -k_la (lateral_offset + L_la heading_error) + (l + EG v^2) kappa",
                    "delta_ref = delta_cmd + k_yaw (v delta_cmd/(l + EG v^2) - yaw_rate)",
                    *CONTROL_LAWS["angle"][1:],
                ],
            },
            "stimuli": {"kappa": {"t": t, "value": kap_t}},
            "source": "car: Rajamani 2012; EPS: Parmar & Hung 2004",
        },
    )
