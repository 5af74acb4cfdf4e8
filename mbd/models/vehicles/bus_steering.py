"""``ackermann_bus_eps``: the O 305 guided bus steered by wire, for the whole pipeline.

Theory and sources: docs/THEORY.md §12.4-12.5.

Plant (continuous): the lateral dynamics of :mod:`mbd.models.vehicles.bus` (Ackermann's
benchmark, mass ``m`` and speed ``v`` uncertain) whose front road-wheel angle is produced
by a steer-by-wire actuator built from the EPS components of
:mod:`mbd.models.vehicles.eps_components` (current-controlled motor, reduction gear,
pinion, "rack", damping, centring spring, steering linkage with the tyre's aligning load)
without the steering column, which a guided bus does not need::

    x = (beta, r, y, psi, motor_i, rack_s, rack_v),  u = (kappa, i_ref)
    psi' = r - v kappa,  y' = v (beta + psi),  delta = rack_s / l_arm,
    F_yf = c_f (delta - beta - l_f r / v)  (front axle force, loads the actuator)

``y`` and ``psi`` are relative to the guide wire of curvature ``kappa``; the sensor
6.12 m ahead of the centre of gravity measures ``y_s = y + l_s psi``.

Controller (discrete, ``Ts`` = 10 ms), the forward-Euler emulation of a continuous
design (:func:`ackermann_bus_eps_closed_loop` is that design, for robust analysis):

- lateral guidance, the benchmark's filtered PD of
  :func:`mbd.models.vehicles.bus.lateral_guidance_controller` on ``e = y_s - y_ref``,
  plus the steady-state steering angle of the wire's curvature at the nominal mass
  ``m_ff``: ``delta_c = -(k_p e + k_d (e - x_f)/T_f) + (l + EG(m_ff) v^2) kappa``,
  ``x_f' = (e - x_f)/T_f``;
- the benchmark's actuator (steering rate ``k_delta (delta_c - delta)``) becomes the
  reference model of the servo: ``delta_ref' = k_delta (delta_c - delta_ref)``, so the
  robustly tuned guidance gains keep their meaning;
- the road-wheel-angle servo with the gains of :func:`mbd.models.vehicles.eps.angle_gains`
  (poles ``(s + w)(s^2 + 2 zeta_n w s + w^2)``, ``w = 2 pi f_n``, on the actuator's
  rack-side model with the tyre's aligning stiffness ``t_trail c_f / l_arm^2``), but
  proportional on the angle error rather than on the angle (PI-D instead of the EPS's
  I-PD): ``i_ref = k_i delta_int + k_p_a (delta_ref - delta) - k_d_a delta_rate``,
  ``delta_int' = delta_ref - delta``.  Same poles, but the reference reaches the
  motor at once: the I-PD's slow reference response (an effective delay of
  ``c_1/c_0`` = 0.1 s at 4 Hz) destabilises the guidance loop of the light bus at
  high speed, which has almost no damping to spare (the benchmark's own loop has a
  worst damping of 0.113).  Current limited to :data:`I_MAX` with a clamping
  anti-windup, ``delta_ref`` to :data:`DELTA_MAX`.

Actuator data (this library's sizing for the O 305 front axle, about 6.5 t axle load;
not from a data sheet): steering arm ``l_arm`` = 0.2 m (the "rack" is the drag-link
travel ``s = l_arm delta``); road wheels, hubs and drums about the kingpins 30 kg m^2
(150 kg per corner at 0.45 m), i.e. 750 kg at the rack; kingpin damping 400 N m s/rad
(10 kN s/m); weight centring from kingpin inclination and caster 6 kN m/rad
(150 kN/m); trail 6 cm; a 24 V motor with ``K_t`` = 0.12 N m/A, 150 A peak, rotor
1.2e-3 kg m^2, through a 20:1 gear and a 12 mm pinion (ball-nut) radius: 30 kN at the
drag link, 6 kN m at the kingpins, five times the aligning moment at the front axle's
largest linear-range force (20 kN).  The current loop keeps the EPS's 1 ms.

Reference (default stimuli, 30 s): a lane change of :data:`LANE_WIDTH` in ``y_ref``
(smooth quintic step over 4 s from t = 2 s) and a curve of the wire (clothoid 2 s,
radius 60 m for 6 s, clothoid 2 s, from t = 12 s).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from mbd.models.component import Component
from mbd.models.connectors import RealInput, RealOutput
from mbd.models.flatten import flatten
from mbd.models.library.rotational import IdealGear
from mbd.models.library.translational import Damper, Mass, Spring
from mbd.models.library.translational import Fixed as Ground
from mbd.models.vehicles.bus import ackermann_bus, lateral_guidance_controller
from mbd.models.vehicles.eps import angle_gains
from mbd.models.vehicles.eps_components import (
    CurrentControlledMotor,
    RackPinion,
    SteeringLinkage,
)
from mbd.system import Continuous, Discrete, ModelError, Parameter, Signal, System

__all__ = [
    "BusSteerByWireActuator",
    "DELTA_MAX",
    "I_MAX",
    "LANE_WIDTH",
    "GAMMA_REGION",
    "TRACKING_BOUND",
    "ackermann_bus_eps",
    "ackermann_bus_eps_closed_loop",
    "bus_steering_stimuli",
]

#: Motor current limit [A] and road-wheel angle command limit [rad] (about 34 deg).
I_MAX = 150.0
DELTA_MAX = 0.6
#: Lateral offset of the default lane change [m].
LANE_WIDTH = 3.5
#: Bound on ``|y_s - y_ref|`` [m] for the default stimuli over the mass range at the
#: nominal speed (checked by the tests).
TRACKING_BOUND = 0.6
#: Default Gamma region of the continuous closed loop (``gamma_region`` keywords).
GAMMA_REGION = {"sigma": 0.1, "zeta": 0.1}


class BusSteerByWireActuator(Component):
    """Steer-by-wire actuator of the bus front axle, from the EPS components.

    Inputs ``i_ref`` [A] (motor current command), ``F_yf`` [N] (front axle lateral
    force); outputs ``delta``, ``delta_rate`` (road-wheel angle and rate), ``i_meas``.
    Data: see the module docstring.
    """

    def build(self) -> None:
        self.i_ref = RealInput("A", "motor current command")
        self.F_yf = RealInput("N", "front axle lateral force")
        self.delta = RealOutput("rad", "road-wheel angle")
        self.delta_rate = RealOutput("rad/s", "road-wheel angle rate")
        self.i_meas = RealOutput("A", "motor current")
        zero = {"start": 0.0, "fixed": True}
        self.motor = CurrentControlledMotor(K_t=0.12, tau_i=1e-3, J_m=1.2e-3, B_m=5e-3)
        self.gear = IdealGear(ratio=20.0)
        self.pinion = RackPinion(r_p=0.012)
        self.rack = Mass(m=750.0, s=zero, v=zero)
        self.rack_damping = Damper(d=10e3)
        self.tyre_centring = Spring(c=150e3)
        self.linkage = SteeringLinkage(l_arm=0.2, t_trail=0.06)
        self.ground = Ground()
        self.connect(self.i_ref, self.motor.i_ref)
        self.connect(self.motor.flange, self.gear.flange_a)
        self.connect(self.gear.flange_b, self.pinion.pinion)
        self.connect(self.pinion.rack, self.rack.flange_a)
        self.connect(self.rack.flange_b, self.rack_damping.flange_b)
        self.connect(self.ground.flange, self.rack_damping.flange_a)
        self.connect(self.rack.flange_b, self.tyre_centring.flange_b)
        self.connect(self.ground.flange, self.tyre_centring.flange_a)
        self.connect(self.rack.flange_b, self.linkage.flange)
        self.connect(self.F_yf, self.linkage.F_yf)
        self.connect(self.linkage.delta, self.delta)
        self.connect(self.linkage.delta_rate, self.delta_rate)
        self.connect(self.motor.i_meas, self.i_meas)


def _controller_params() -> list[Parameter]:
    g = lateral_guidance_controller()
    return [
        Parameter("k_delta", g.k_delta, "1/s", "guidance: reference-model bandwidth of the servo"),
        Parameter("k_p", g.k_p, "rad/m", "guidance: proportional gain on the sensor offset"),
        Parameter("k_d", g.k_d, "rad.s/m", "guidance: derivative gain on the sensor offset"),
        Parameter("T_f", g.T, "s", "guidance: derivative filter time constant"),
        Parameter("m_ff", 16000.0, "kg", "curvature feedforward: nominal mass"),
        Parameter("f_n", 4.0, "Hz", "angle servo: design natural frequency"),
        Parameter("zeta_n", 0.8, "", "angle servo: design damping"),
    ]


def _smooth_step(t: np.ndarray, t0: float, duration: float) -> np.ndarray:
    s = np.clip((t - t0) / duration, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


def bus_steering_stimuli(duration: float = 30.0, dt: float = 0.05) -> dict[str, dict]:
    """The default reference: lane change in ``y_ref`` and a curve of the wire ``kappa``.

    Returns ``{"y_ref": {"t", "value"}, "kappa": {"t", "value"}}`` (see the module
    docstring for the profile).
    """
    t = np.round(np.arange(0.0, duration + dt / 2, dt), 9)
    y_ref = LANE_WIDTH * _smooth_step(t, 2.0, 4.0)
    ramp = np.clip((t - 12.0) / 2.0, 0, 1) - np.clip((t - 20.0) / 2.0, 0, 1)
    kappa = ramp / 60.0
    tl = [float(a) for a in t]
    return {
        "y_ref": {"t": tl, "value": [float(a) for a in y_ref]},
        "kappa": {"t": tl, "value": [float(a) for a in kappa]},
    }


def _sat(x: Any, lim: Any) -> Any:
    return ca.fmin(ca.fmax(x, -lim), lim)


class _Parts:
    """The plant's equations and the controller's law in one parameter vector."""

    def __init__(self, mass: float, speed: float) -> None:
        bus = ackermann_bus(mass, speed)
        act = flatten(BusSteerByWireActuator(), "bus_sbw_actuator")
        self.actuator = act
        # the components bound their parameters below by 0; here only m and v are
        # uncertain (the range robust analysis sweeps)
        fixed = [replace(q, min=None, max=None) for q in act.parameters]
        self.params = list(bus.parameters) + fixed + _controller_params()
        self.p = ca.SX.sym("p", len(self.params))
        self.pv = {q.name: self.p[i] for i, q in enumerate(self.params)}
        self.n_bus = len(bus.parameters)

    def plant(self, x: Any, kappa: Any, i_ref: Any) -> tuple[Any, dict[str, Any]]:
        """``(xdot, outputs)`` of the plant for states ``x`` (bus 4, actuator 3)."""
        pv, act = self.pv, self.actuator.continuous
        beta, r, y, psi = (x[i] for i in range(4))
        xa = x[4:]
        pa = self.p[self.n_bus : self.n_bus + len(self.actuator.parameters)]
        probe = ca.SX.sym("probe", len(act.inputs))
        ya = act.g(xa, probe, pa)
        delta = ya[act.output_names.index("delta")]
        if ca.depends_on(delta, probe):
            raise ModelError(
                "ackermann_bus_eps: the actuator's road-wheel angle depends on its inputs, "
                "which would close an algebraic loop with the front tyre force"
            )
        m, v, l_f, l_r = pv["m"], pv["v"], pv["l_f"], pv["l_r"]
        c_f, c_r, J = pv["c_f"], pv["c_r"], pv["i2"] * pv["m"]
        F_yf = c_f * (delta - beta - l_f * r / v)
        F_yr = c_r * (-beta + l_r * r / v)
        ua = {"i_ref": i_ref, "F_yf": F_yf}
        ua = ca.vertcat(*[ua[n] for n in act.input_names])
        xdot = ca.vertcat(
            (F_yf + F_yr) / (m * v) - r,
            (l_f * F_yf - l_r * F_yr) / J,
            v * (beta + psi),
            r - v * kappa,
            act.f(xa, ua, pa),
        )
        ya = act.g(xa, ua, pa)
        out = {n: ya[i] for i, n in enumerate(act.output_names)}
        out.update({"y_s": y + pv["l_s"] * psi, "yaw_rate": r, "F_yf": F_yf, "y_cg": y})
        return xdot, out

    def servo_gains(self) -> tuple[Any, Any, Any]:
        """Gains ``(k_p_a, k_i, k_d_a)`` of the angle servo, the tyre's aligning stiffness
        included in the design model."""
        pv = self.pv
        stiff = pv["linkage_t_trail"] * pv["c_f"] / pv["linkage_l_arm"] ** 2
        design = {**pv, "tyre_centring_c": pv["tyre_centring_c"] + stiff}
        return angle_gains(design, pv["f_n"], pv["zeta_n"])

    def law(self, z: Any, w: dict[str, Any]) -> tuple[Any, Any, Any]:
        """Continuous-time controller: ``(zdot, i_raw, delta_ref)``, ``z = (x_f, d_ref, int)``.

        ``w``: ``y_s``, ``y_ref``, ``kappa``, ``delta``, ``delta_rate``.
        """
        pv = self.pv
        x_f, d_ref, d_int = z[0], z[1], z[2]
        e = w["y_s"] - w["y_ref"]
        l = pv["l_f"] + pv["l_r"]
        eg = pv["m_ff"] * (pv["l_r"] / pv["c_f"] - pv["l_f"] / pv["c_r"]) / l
        d_c = (
            -(pv["k_p"] * e + pv["k_d"] * (e - x_f) / pv["T_f"])
            + (l + eg * pv["v"] ** 2) * w["kappa"]
        )
        kp, ki, kd = self.servo_gains()
        i_raw = ki * d_int + kp * (d_ref - w["delta"]) - kd * w["delta_rate"]
        zdot = ca.vertcat((e - x_f) / pv["T_f"], pv["k_delta"] * (d_c - d_ref), d_ref - w["delta"])
        return zdot, i_raw, d_ref


_BUS_STATES = [
    Signal("beta", "rad", description="side-slip angle at the CG"),
    Signal("r", "rad/s", description="yaw rate"),
    Signal("y", "m", description="lateral displacement of the CG from the guide wire"),
    Signal("psi", "rad", description="heading relative to the guide wire"),
]
_CTRL_STATES = [
    Signal("x_f", "m", description="low-passed sensor offset (derivative filter)"),
    Signal("delta_cmd", "rad", description="reference-model road-wheel angle"),
    Signal("delta_int", "rad.s", description="integral of the servo angle error"),
]
_REF_INPUTS = [
    # a wire no tighter than 10 m radius: a 12 m city bus turns no tighter (this library's bound)
    Signal("kappa", "1/m", description="curvature of the guide wire", min=-0.1, max=0.1),
    Signal(
        "y_ref",
        "m",
        description="commanded lateral offset of the sensor from the wire",
        min=-5.0,
        max=5.0,
    ),
]


def _plant_outputs(act: System) -> list[Signal]:
    """The plant's outputs with their physical ranges (the DBC documents them, the
    controller's guard clamps its inputs to them, :mod:`mbd.guard`).

    Offsets from the wire within +-5 m (the guide-wire sensor's lateral range, this
    library's assumption, beyond a lane's width); the road-wheel angle within the
    steering lock of +-0.7 rad (40 deg, above the command limit :data:`DELTA_MAX`); its
    rate within +-20 rad/s: the drag link is driven by at most the motor's peak force
    ``150 A K_t G / r_p`` = 30 kN, the aligning load ``t_trail mu F_z / l_arm`` = 32 kN
    (``mu`` <= 1, the front axle's load at the largest mass, 32 t) and the centring spring
    at the lock (21 kN), against its damping ``10 kN s/m + B_m (G/r_p)^2`` = 23.9 kN s/m,
    so it moves at most 3.5 m/s, 17.5 rad/s at the road wheels.
    """
    by = {s.name: s for s in act.continuous.outputs}
    return [
        Signal(
            "y_s",
            "m",
            description="displacement at the sensor, 6.12 m ahead of the CG",
            min=-5.0,
            max=5.0,
        ),
        Signal("yaw_rate", "rad/s", min=-1.0, max=1.0),
        Signal("y_cg", "m", description="displacement of the CG", min=-5.0, max=5.0),
        Signal("F_yf", "N", description="front axle lateral force", min=-1e5, max=1e5),
        replace(by["delta"], min=-0.7, max=0.7),
        replace(by["delta_rate"], min=-20.0, max=20.0),
        replace(by["i_meas"], min=-I_MAX, max=I_MAX),
    ]


def _metadata(Ts: float | None) -> dict[str, Any]:
    plant = [
        "beta' = (F_yf + F_yr)/(m v) - r,  r' = (l_f F_yf - l_r F_yr)/(i2 m)",
        "F_yf = c_f (delta - beta - l_f r/v),  F_yr = c_r (l_r r/v - beta)",
        "y' = v (beta + psi),  psi' = r - v kappa,  y_s = y + l_s psi",
        "actuator: EPS components (motor + gear + pinion + rack), delta = rack_s/linkage_l_arm,"
        " tyre load t_trail F_yf/l_arm",
    ]
    law = [
        "e = y_s - y_ref,  x_f' = (e - x_f)/T_f",
        "delta_c = -(k_p e + k_d (e - x_f)/T_f) + (l + EG(m_ff) v^2) kappa",
        "delta_cmd' = k_delta (delta_c - delta_cmd),  delta_ref = sat(delta_cmd, 0.6 rad)",
        "delta_int' = delta_ref - delta,  i_ref = sat(k_i delta_int + k_p_a (delta_ref - delta)"
        " - k_d_a delta_rate, 150 A)",
        "servo gains place (s + w)(s^2 + 2 zeta_n w s + w^2), w = 2 pi f_n",
    ]
    if Ts is not None:
        law.append(f"sampled every Ts = {Ts:g} s: z+ = z + Ts z' (integrator held when saturated)")
    return {
        "equations": {"continuous": plant, "discrete" if Ts else "controller": law},
        "gamma_region": dict(GAMMA_REGION),
        "source": "bus: Ackermann 1993, SLICOT CTDSX 2.7; actuator: EPS components "
        "(Parmar & Hung 2004 structure), bus sizing in mbd.models.vehicles.bus_steering",
    }


def ackermann_bus_eps(mass: float = 16000.0, speed: float = 10.0, Ts: float = 0.01) -> System:
    """The guided bus with its steer-by-wire actuator and sampled controller (hybrid).

    Parameters
    ----------
    mass, speed:
        Nominal mass [kg] in [9950, 32000] and speed [m/s] in [1, 20]; both are
        uncertain parameters with the benchmark's ranges.
    Ts:
        Controller sample period [s].

    Returns
    -------
    System
        Plant inputs ``kappa`` (external), ``i_ref`` (controller); controller inputs
        ``y_s``, ``y_ref``, ``kappa``, ``delta``, ``delta_rate``; default stimuli in
        ``metadata["stimuli"]`` (:func:`bus_steering_stimuli`), the Gamma region of the
        continuous design in ``metadata["gamma_region"]``.
    """
    parts = _Parts(mass, speed)
    act = parts.actuator
    p = parts.p
    x = ca.SX.sym("x", 4 + len(act.continuous.states))
    u = ca.SX.sym("u", 2)
    xdot, out = parts.plant(x, u[0], u[1])
    outs = _plant_outputs(act)
    plant = Continuous.from_sx(
        states=_BUS_STATES + list(act.continuous.states),
        inputs=[_REF_INPUTS[0], Signal("i_ref", "A", description="motor current command")],
        outputs=outs,
        x=x,
        u=u,
        p=p,
        xdot=xdot,
        y=ca.vertcat(*[out[s.name] for s in outs]),
    )
    z = ca.SX.sym("z", 3)
    names = ["y_s", "y_ref", "kappa", "delta", "delta_rate"]
    wc = ca.SX.sym("w", len(names))
    w = {n: wc[i] for i, n in enumerate(names)}
    zdot, i_raw, d_ref = parts.law(z, w)
    d_lim = _sat(d_ref, DELTA_MAX)
    i_ref = _sat(i_raw, I_MAX)
    # clamping anti-windup: hold the servo integrator while the current saturates in the
    # direction of the angle error
    e_ang = d_lim - w["delta"]
    hold = ca.logic_and(ca.fabs(i_raw) >= I_MAX, ca.sign(e_ang) == ca.sign(i_raw))
    z_next = ca.vertcat(
        z[0] + Ts * zdot[0],
        _sat(z[1] + Ts * zdot[1], DELTA_MAX),
        ca.if_else(hold, z[2], z[2] + Ts * e_ang),
    )
    by = {s.name: s for s in outs + _REF_INPUTS}
    ctrl = Discrete.from_sx(
        Ts=Ts,
        states=_CTRL_STATES,
        inputs=[by[n] for n in names],
        outputs=[
            Signal(
                "i_ref", "A", description="motor current command", min=-I_MAX, max=I_MAX, safe=0.0
            ),
            Signal(
                "delta_ref",
                "rad",
                description="road-wheel angle command",
                min=-DELTA_MAX,
                max=DELTA_MAX,
                safe=0.0,
            ),
        ],  # fmt: skip
        z=z,
        u=wc,
        p=p,
        z_next=z_next,
        y=ca.vertcat(i_ref, d_lim),
    )
    meta = _metadata(Ts)
    stim = bus_steering_stimuli()
    meta.update({"stimuli": stim, "duration": stim["kappa"]["t"][-1]})
    meta["tracking_error_bound"] = {"y_s - y_ref": TRACKING_BOUND}
    return System(
        "ackermann_bus_eps",
        parameters=parts.params,
        continuous=plant,
        discrete=ctrl,
        description=f"O 305 guided bus, steer-by-wire actuator, lateral guidance + angle "
        f"servo every {Ts * 1e3:g} ms; uncertain mass and speed",
        metadata=meta,
    )


def ackermann_bus_eps_closed_loop(mass: float = 16000.0, speed: float = 10.0) -> System:
    """The continuous-time design of :func:`ackermann_bus_eps`: plant and controller in one
    continuous partition (no saturation, no sampling), for robust Gamma analysis.

    States: the plant's seven and the controller's ``x_f``, ``delta_cmd``, ``delta_int``.
    Inputs ``kappa``, ``y_ref``; outputs those of the plant.  ``m`` and ``v`` carry the
    benchmark's ranges; ``metadata["gamma_region"]`` is the region the tests verify.
    """
    parts = _Parts(mass, speed)
    act = parts.actuator
    nx = 4 + len(act.continuous.states)
    x = ca.SX.sym("x", nx + 3)
    u = ca.SX.sym("u", 2)
    kappa, y_ref = u[0], u[1]
    z = x[nx:]
    # the controller reads plant outputs, which depend on the current command only through
    # states (no feed-through), so evaluate them with a zero current first
    _, out0 = parts.plant(x[:nx], kappa, 0.0)
    w = {"y_s": out0["y_s"], "y_ref": y_ref, "kappa": kappa}
    w.update(delta=out0["delta"], delta_rate=out0["delta_rate"])
    zdot, i_raw, _ = parts.law(z, w)
    xdot, out = parts.plant(x[:nx], kappa, i_raw)
    outs = _plant_outputs(act)
    loop = Continuous.from_sx(
        states=_BUS_STATES + list(act.continuous.states) + _CTRL_STATES,
        inputs=_REF_INPUTS,
        outputs=outs,
        x=x,
        u=u,
        p=parts.p,
        xdot=ca.vertcat(xdot, zdot),
        y=ca.vertcat(*[out[s.name] for s in outs]),
    )
    return System(
        "ackermann_bus_eps_loop",
        parameters=parts.params,
        continuous=loop,
        description="O 305 guided bus with steer-by-wire servo, continuous-time closed loop; "
        "uncertain mass and speed",
        metadata=_metadata(None),
    )
