"""The standard library against analytic solutions, transfer functions and energy balances."""

import control
import numpy as np
import pytest
from scipy.integrate import simpson

from mbd.models import Component, RealInput, RealOutput, flatten
from mbd.models.library import blocks, electrical, rotational, translational
from mbd.models.library.electrical import (
    Capacitor,
    ConstantVoltage,
    CurrentSensor,
    DCMotor,
    Ground,
    Inductor,
    Resistor,
    VoltageSensor,
    VoltageSource,
)
from mbd.simulation import simulate


class Torsion(Component):
    """An inertia on a torsional spring to the housing, with angle and speed sensors."""

    def build(self):
        self.fix = rotational.Fixed()
        self.spring = rotational.Spring(c=40.0)
        self.body = rotational.Inertia(J=0.1, phi=0.3)
        self.angle = rotational.AngleSensor()
        self.speed = rotational.SpeedSensor()
        self.phi = RealOutput("rad")
        self.w = RealOutput("rad/s")
        self.connect(self.fix.flange, self.spring.flange_a)
        self.connect(self.spring.flange_b, self.body.flange_a)
        self.connect(self.body.flange_b, self.angle.flange)
        self.connect(self.body.flange_b, self.speed.flange)
        self.connect(self.angle.phi, self.phi)
        self.connect(self.speed.w, self.w)


def test_torsional_oscillator_is_a_cosine():
    sys = flatten(Torsion())
    res = simulate(sys, 1.0, dt=1e-3)
    wn = np.sqrt(40.0 / 0.1)
    # RK4 at w_n dt = 0.02: global error ~ (w_n dt)^4 w_n t / 120 ~ 3e-8 of the amplitude
    assert np.allclose(res["phi"], 0.3 * np.cos(wn * res.t), atol=3e-8)
    assert np.allclose(res["w"], -0.3 * wn * np.sin(wn * res.t), atol=3e-8 * wn)


class MassOnSpringDamper(Component):
    def build(self):
        self.F = RealInput("N")
        self.src = translational.ForceSource()
        self.mass = translational.Mass(m=2.0)
        self.sd = translational.SpringDamper(c=50.0, d=3.0)
        self.wall = translational.Fixed(s0=0.5)
        self.pos = translational.PositionSensor()
        self.vel = translational.SpeedSensor()
        self.s = RealOutput("m")
        self.v = RealOutput("m/s")
        self.connect(self.F, self.src.f)
        self.connect(self.src.flange, self.mass.flange_b)
        self.connect(self.wall.flange, self.sd.flange_a)
        self.connect(self.sd.flange_b, self.mass.flange_a)
        self.connect(self.mass.flange_b, self.pos.flange)
        self.connect(self.mass.flange_b, self.vel.flange)
        self.connect(self.pos.s, self.s)
        self.connect(self.vel.v, self.v)


def test_translational_mass_spring_damper_transfer_function():
    sys = flatten(MassOnSpringDamper(**{"mass.s": 0.5}))
    lin = sys.linearize()
    G = lin[sys.output_names.index("s"), 0]
    ref = control.tf([1.0], [2.0, 3.0, 50.0])
    for s in (0.5j, 3j, 10j):
        assert control.evalfr(G, s) == pytest.approx(control.evalfr(ref, s), rel=1e-12)
    res = simulate(sys, 20.0, dt=1e-2, inputs={"F": 5.0})  # static deflection F/c
    assert res["s"][-1] == pytest.approx(0.5 + 5.0 / 50.0, abs=1e-6)


class RC(Component):
    def build(self):
        self.src = ConstantVoltage(V=5.0)
        self.r = Resistor(R=1e3)
        self.c = Capacitor(C=1e-4)
        self.gnd = Ground()
        self.meter = VoltageSensor()
        self.vc = RealOutput("V")
        self.connect(self.src.p, self.r.p)
        self.connect(self.r.n, self.c.p)
        self.connect(self.c.n, self.src.n)
        self.connect(self.src.n, self.gnd.p)
        self.connect(self.c.p, self.meter.p)
        self.connect(self.c.n, self.meter.n)
        self.connect(self.meter.v_meas, self.vc)


def test_rc_charging_curve():
    res = simulate(flatten(RC()), 0.5, dt=1e-3)
    assert np.allclose(res["vc"], 5.0 * (1 - np.exp(-res.t / 0.1)), atol=1e-9)


class RL(Component):
    def build(self):
        self.u = RealInput("V")
        self.src = VoltageSource()
        self.amp = CurrentSensor()
        self.r = Resistor(R=2.0)
        self.ind = Inductor(L=0.1)
        self.gnd = Ground()
        self.i = RealOutput("A")
        self.connect(self.u, self.src.u)
        self.connect(self.src.p, self.amp.p)
        self.connect(self.amp.n, self.r.p)
        self.connect(self.r.n, self.ind.p)
        self.connect(self.ind.n, self.src.n)
        self.connect(self.gnd.p, self.src.n)
        self.connect(self.amp.i_meas, self.i)


def test_rl_current_rise():
    res = simulate(flatten(RL()), 0.3, dt=1e-3, inputs={"u": 4.0})
    assert np.allclose(res["i"], 2.0 * (1 - np.exp(-res.t * 20.0)), atol=1e-8)


class MotorEnergy(Component):
    def build(self):
        self.u = RealInput("V")
        self.src = VoltageSource()
        self.gnd = Ground()
        self.motor = DCMotor(R=0.8, L=5e-3, k=0.07, J=2e-4, b=1e-4)
        self.load = rotational.Inertia(J=1e-3)
        self.connect(self.u, self.src.u)
        self.connect(self.src.p, self.motor.p)
        self.connect(self.src.n, self.motor.n)
        self.connect(self.src.n, self.gnd.p)
        self.connect(self.motor.flange, self.load.flange_a)


def test_dc_motor_energy_balance():
    """Energy in = copper and bearing losses + magnetic and kinetic energy (lossless EMF)."""
    sys = flatten(MotorEnergy(), outputs=["motor.inductor.i", "load.w"])
    res = simulate(sys, 0.5, dt=2.5e-4, inputs={"u": 6.0})
    i, w, t = res["motor_inductor_i"], res["load_w"], res.t
    e_in = simpson(6.0 * i, x=t)
    losses = simpson(0.8 * i**2 + 1e-4 * w**2, x=t)
    stored = 0.5 * 5e-3 * i[-1] ** 2 + 0.5 * (2e-4 + 1e-3) * w[-1] ** 2
    assert e_in == pytest.approx(losses + stored, rel=1e-6)


class BlockChain(Component):
    """Sum, Gain, Limiter, Integrator and FirstOrder in a row: each checks the next."""

    def build(self):
        self.a = RealInput()
        self.b = RealInput()
        self.sum = blocks.Sum(signs=(1, -1))
        self.gain = blocks.Gain(k=3.0)
        self.lim = blocks.Limiter(y_min=-2.0, y_max=2.0)
        self.integ = blocks.Integrator(k=0.5)
        self.lag = blocks.FirstOrder(k=2.0, T=0.2)
        self.y_lim = RealOutput()
        self.y_int = RealOutput()
        self.y_lag = RealOutput()
        self.connect(self.a, self.sum.u1)
        self.connect(self.b, self.sum.u2)
        self.connect(self.sum.y, self.gain.u)
        self.connect(self.gain.y, self.lim.u)
        self.connect(self.lim.y, self.integ.u)
        self.connect(self.lim.y, self.lag.u)
        self.connect(self.lim.y, self.y_lim)
        self.connect(self.integ.y, self.y_int)
        self.connect(self.lag.y, self.y_lag)


def test_signal_blocks():
    sys = flatten(BlockChain())
    res = simulate(sys, 1.0, dt=1e-3, inputs={"a": lambda t: t, "b": 0.2})
    t = res.t
    lim = np.clip(3.0 * (t - 0.2), -2.0, 2.0)
    assert np.allclose(res["y_lim"], lim, atol=1e-12)
    # integral of the clipped ramp, and the first-order lag of it (RK4 is exact to ~1e-9)
    tt = np.linspace(0, 1, 20001)
    u = np.clip(3.0 * (tt - 0.2), -2.0, 2.0)
    integ = 0.5 * np.concatenate([[0], np.cumsum((u[1:] + u[:-1]) / 2 * np.diff(tt))])
    assert np.allclose(res["y_int"], np.interp(t, tt, integ), atol=1e-6)
    ss = control.ss(-5.0, 10.0, 1.0, 0.0)  # 2 / (0.2 s + 1)
    ref = control.forced_response(ss, tt, u).outputs
    assert np.allclose(res["y_lag"], np.interp(t, tt, ref), atol=1e-5)


class Loop(Component):
    def __init__(self, controller, **kw):
        self.controller = controller
        super().__init__(**kw)

    def build(self):
        self.r = RealInput()
        self.y = RealOutput()
        self.ctrl = self.controller
        self.plant = blocks.FirstOrder(k=1.5, T=0.4)
        self.connect(self.r, self.ctrl.r)
        self.connect(self.plant.y, self.ctrl.y_m)
        self.connect(self.ctrl.u, self.plant.u)
        self.connect(self.plant.y, self.y)


def test_continuous_pid_loop_matches_the_closed_loop_transfer_function():
    k, Ti, Td, Nd = 2.0, 0.5, 0.05, 8.0
    sys = flatten(Loop(blocks.PID(k=k, Ti=Ti, Td=Td, Nd=Nd)))
    Tf = Td / Nd
    s = control.tf("s")
    C = k * (1 + 1 / (Ti * s) + Td * s / (Tf * s + 1))
    P = 1.5 / (0.4 * s + 1)
    T = control.feedback(C * P, 1)
    t = np.linspace(0, 2, 201)
    ref = control.step_response(T, t).outputs.ravel()
    res = simulate(sys, 2.0, dt=1e-3, inputs={"r": 1.0}, method="cvodes")
    assert np.allclose(res["y"][::10], ref, atol=1e-8)


class OpenPI(Component):
    def build(self):
        self.r = RealInput()
        self.y_m = RealInput()
        self.pi = blocks.PI(k=2.0, Ti=0.5, Tt=0.2, u_min=-1.0, u_max=1.0)
        self.u = RealOutput()
        self.connect(self.r, self.pi.r)
        self.connect(self.y_m, self.pi.y_m)
        self.connect(self.pi.u, self.u)


def test_pi_limits_and_back_calculation_anti_windup():
    sys = flatten(OpenPI(), outputs=["pi.x_i", "pi.v"])
    res = simulate(sys, 5.0, dt=1e-2, inputs={"r": 1.0, "y_m": 0.0})
    assert np.max(res["u"]) <= 1.0 + 1e-15
    # saturated equilibrium: k/Ti e + (u_max - v)/Tt = 0 -> v = u_max + Tt k e / Ti
    assert res["pi_v"][-1] == pytest.approx(1.0 + 0.2 * 2.0 / 0.5, rel=1e-6)
    assert res["pi_x_i"][-1] == pytest.approx(1.0 + 0.8 - 2.0, rel=1e-6)


def test_discrete_pid_loop_matches_the_hand_written_recurrence():
    Ts, k, Ti, Td, Nd, Tt = 0.02, 1.2, 0.3, 0.04, 5.0, 0.1
    ctrl = blocks.DiscretePID(Ts, k=k, Ti=Ti, Td=Td, Nd=Nd, Tt=Tt, u_min=-0.8, u_max=0.8)
    sys = flatten(Loop(ctrl))
    assert sys.discrete.Ts == Ts and len(sys.discrete.states) == 3
    res = simulate(sys, 1.0, dt=1e-3, inputs={"r": 1.0})
    # reference: the PID recurrence of the module docstring, with the exact ZOH plant
    a = np.exp(-Ts / 0.4)
    y = xi = e_prev = d_prev = 0.0
    Tf = Td / Nd
    ys, us = [], []
    for _ in range(int(round(1.0 / Ts))):
        e = 1.0 - y
        d = (Tf * d_prev + k * Td * (e - e_prev)) / (Tf + Ts)
        v = k * e + xi + d
        u = min(max(v, -0.8), 0.8)
        ys.append(y)
        us.append(u)
        xi += k * Ts / Ti * e + Ts / Tt * (u - v)
        e_prev, d_prev = e, d
        y = a * y + (1 - a) * 1.5 * u
    samples = np.arange(len(ys)) * int(round(Ts / 1e-3))
    assert np.allclose(res["y"][samples], ys, atol=1e-9)
    assert np.allclose(res["ctrl_u"][samples], us, atol=1e-9)


def test_library_modules_export_their_components():
    for mod in (rotational, translational, electrical, blocks):
        for name in mod.__all__:
            assert getattr(mod, name).__doc__, f"{mod.__name__}.{name} has no docstring"


class Measured(Component):
    """tau -> J1 -> torque sensor -> J2, and F -> m1 -> force sensor -> m2."""

    def build(self):
        self.tau = RealInput("N.m")
        self.src = rotational.TorqueSource()
        self.J1, self.J2 = rotational.Inertia(J=0.5), rotational.Inertia(J=1.5)
        self.ts = rotational.TorqueSensor()
        self.t_meas = RealOutput("N.m")
        self.connect(self.tau, self.src.tau)
        self.connect(self.src.flange, self.J1.flange_a)
        self.connect(self.J1.flange_b, self.ts.flange_a)
        self.connect(self.ts.flange_b, self.J2.flange_a)
        self.connect(self.ts.tau, self.t_meas)
        self.F = blocks.Constant(k=3.0, unit="N")
        self.fsrc = translational.ForceSource()
        self.m1, self.m2 = translational.Mass(m=1.0), translational.Mass(m=2.0)
        self.fs = translational.ForceSensor()
        self.f_meas = RealOutput("N")
        self.connect(self.F.y, self.fsrc.f)
        self.connect(self.fsrc.flange, self.m1.flange_a)
        self.connect(self.m1.flange_b, self.fs.flange_a)
        self.connect(self.fs.flange_b, self.m2.flange_a)
        self.connect(self.fs.f, self.f_meas)


def test_torque_and_force_sensors_measure_what_drives_the_far_body():
    sys = flatten(Measured())
    y = np.array(sys.g(np.zeros(len(sys.states)), [2.0], sys.p0)).ravel()
    t_meas, f_meas = y[sys.output_names.index("t_meas")], y[sys.output_names.index("f_meas")]
    assert t_meas == pytest.approx(1.5 * 2.0 / (0.5 + 1.5), rel=1e-14)  # J2 * tau / (J1 + J2)
    assert f_meas == pytest.approx(2.0 * 3.0 / 3.0, rel=1e-14)  # m2 * F / (m1 + m2)


class Positioned(Component):
    def build(self):
        self.ref = RealInput("rad")
        self.pos = rotational.Position(f_crit=5.0)
        self.body = rotational.Inertia(J=0.2)
        self.ts = rotational.TorqueSensor()
        self.tau = RealOutput("N.m")
        self.phi = RealOutput("rad")
        self.angle = rotational.AngleSensor()
        self.connect(self.ref, self.pos.phi_ref)
        self.connect(self.pos.flange, self.ts.flange_a)
        self.connect(self.ts.flange_b, self.body.flange_a)
        self.connect(self.body.flange_b, self.angle.flange)
        self.connect(self.angle.phi, self.phi)
        self.connect(self.ts.tau, self.tau)


def test_position_source_follows_the_critically_damped_filter():
    sys = flatten(Positioned())
    res = simulate(sys, 0.5, dt=1e-3, inputs={"ref": 1.0}, method="cvodes")
    wc, t = 2 * np.pi * 5.0, res.t
    assert np.allclose(res["phi"], 1 - (1 + wc * t) * np.exp(-wc * t), atol=1e-8)
    # the torque it takes: J * phi'' with phi'' = wc^2 (1 - wc t) e^{-wc t}
    assert np.allclose(res["tau"], 0.2 * wc**2 * (1 - wc * t) * np.exp(-wc * t), atol=1e-6)


class FeedForwardPI(Component):
    def build(self):
        self.r, self.y_m, self.ff = RealInput(), RealInput(), RealInput()
        self.pi = blocks.PI(k=2.0, Ti=0.5, u_min=-5.0, u_max=5.0)
        self.u = RealOutput()
        self.connect(self.r, self.pi.r)
        self.connect(self.y_m, self.pi.y_m)
        self.connect(self.ff, self.pi.u_ff)
        self.connect(self.pi.u, self.u)


def test_optional_feed_forward_input():
    # unconnected (OpenPI): it holds its default 0; connected: it adds before the limits
    plain = flatten(OpenPI())
    assert "pi_u_ff" not in [s.name for s in plain.inputs]
    sys = flatten(FeedForwardPI())
    y = lambda r, ff: float(sys.g([0.0], [r, 0.0, ff], sys.p0)[0])  # noqa: E731
    assert y(0.5, 0.7) == pytest.approx(2.0 * 0.5 + 0.7)
    assert y(0.5, 9.0) == 5.0  # limited


class Pushed(Component):
    def build(self):
        self.ref = RealInput("m")
        self.pos = translational.Position(f_crit=2.0)
        self.fs = translational.ForceSensor()
        self.body = translational.Mass(m=3.0)
        self.f = RealOutput("N")
        self.connect(self.ref, self.pos.s_ref)
        self.connect(self.pos.flange, self.fs.flange_a)
        self.connect(self.fs.flange_b, self.body.flange_a)
        self.connect(self.fs.f, self.f)


def test_translational_position_source_pushes_with_m_times_acceleration():
    sys = flatten(Pushed(), outputs=["body.s"])
    res = simulate(sys, 1.0, dt=1e-3, inputs={"ref": 0.5}, method="cvodes")
    wc, t = 2 * np.pi * 2.0, res.t
    assert np.allclose(res["body_s"], 0.5 * (1 - (1 + wc * t) * np.exp(-wc * t)), atol=1e-8)
    assert np.allclose(res["f"], 3.0 * 0.5 * wc**2 * (1 - wc * t) * np.exp(-wc * t), atol=1e-6)
