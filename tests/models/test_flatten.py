"""Flattening component models: analytic references for index-1 and index-reduced models."""

import control
import numpy as np
import pytest

from mbd.models import Component, RealInput, RealOutput, der, flatten
from mbd.models.library.electrical import DCMotor, Ground, VoltageSource
from mbd.models.library.rotational import (
    Damper,
    Fixed,
    IdealGear,
    Inertia,
    SpeedSensor,
    Spring,
    TorqueSource,
)
from mbd.simulation import simulate

MOTOR = {"R": 1.2, "L": 2.5e-3, "k": 0.06, "J": 4e-5, "b": 2e-5}


class MotorOnBench(Component):
    """Voltage-driven DC motor with its speed as the output."""

    def build(self):
        self.u = RealInput("V")
        self.w = RealOutput("rad/s")
        self.src = VoltageSource()
        self.gnd = Ground()
        self.motor = DCMotor(**MOTOR)
        self.sensor = SpeedSensor()
        self.connect(self.u, self.src.u)
        self.connect(self.src.p, self.motor.p)
        self.connect(self.src.n, self.motor.n)
        self.connect(self.src.n, self.gnd.p)
        self.connect(self.motor.flange, self.sensor.flange)
        self.connect(self.sensor.w, self.w)


def test_dc_motor_from_components_has_two_states_and_the_analytic_step_response():
    sys = flatten(MotorOnBench())
    assert len(sys.states) == 2
    assert {s.name for s in sys.states} == {"motor_inductor_i", "motor_rotor_w"}
    R, L, k, J, b = (MOTOR[n] for n in ("R", "L", "k", "J", "b"))
    # w/V = k / ((L s + R)(J s + b) + k^2), built independently of the flattened model
    tf = control.tf([k], np.polyadd(np.polymul([L, R], [J, b]), [k * k]))
    t = np.linspace(0.0, 0.05, 51)
    ref = control.step_response(tf, t).outputs.ravel()
    res = simulate(sys, 0.05, dt=1e-3, inputs={"u": 1.0}, method="cvodes", rtol=1e-12, atol=1e-14)
    assert np.max(np.abs(res["w"] - ref)) <= 1e-9  # rad/s, of a 16 rad/s response


class GearTrain(Component):
    """Torque source -> motor inertia -> ideal gear -> load inertia with damping (index 3)."""

    def build(self):
        self.tau = RealInput("N.m")
        self.src = TorqueSource()
        self.J1 = Inertia(J=0.01)
        self.gear = IdealGear(ratio=5.0)
        self.J2 = Inertia(J=2.0)
        self.d = Damper(d=0.3)
        self.fix = Fixed()
        self.connect(self.tau, self.src.tau)
        self.connect(self.src.flange, self.J1.flange_a)
        self.connect(self.J1.flange_b, self.gear.flange_a)
        self.connect(self.gear.flange_b, self.J2.flange_a)
        self.connect(self.J2.flange_b, self.d.flange_b)
        self.connect(self.fix.flange, self.d.flange_a)


def test_two_inertias_through_an_ideal_gear_reduce_to_one_degree_of_freedom():
    sys = flatten(GearTrain(), outputs=["J1.phi", "J2.phi", "J1.w", "J2.w"], prune_states=False)
    assert sys.metadata["equation_counts"]["differentiated"] > 0
    assert len(sys.states) == 2  # one angle and one speed survive the dummy derivatives
    J1, J2, r, d = 0.01, 2.0, 5.0, 0.3
    Jeff = J2 + r * r * J1  # load-side inertia
    lin = sys.linearize()
    w_out = sys.output_names.index("J2_w")
    G = control.ss2tf(lin[w_out, 0])
    ref = control.tf([r], [Jeff, d])  # w2/tau
    assert np.allclose(control.evalfr(G, 2j), control.evalfr(ref, 2j), rtol=1e-12)
    res = simulate(sys, 2.0, dt=1e-2, inputs={"tau": 0.7})
    t = res.t
    w2 = 0.7 * r / d * (1 - np.exp(-d / Jeff * t))
    assert np.allclose(res["J2_w"], w2, atol=1e-9)
    assert np.allclose(res["J1_w"], r * res["J2_w"], atol=1e-12)
    assert np.allclose(res["J1_phi"], r * res["J2_phi"], atol=1e-12)


def test_fixed_start_of_a_dummy_state_is_met_through_the_constraint():
    model = GearTrain(**{"J1.phi": 1.0})  # fix the motor angle, which is not a state
    sys = flatten(model, outputs=["J1.phi", "J2.phi"], prune_states=False)
    res = simulate(sys, 0.01, dt=1e-3, inputs={"tau": 0.0})
    assert res["J1_phi"][0] == pytest.approx(1.0, abs=1e-12)
    assert res["J2_phi"][0] == pytest.approx(0.2, abs=1e-12)


def test_unobserved_states_are_pruned_only_when_asked():
    assert len(flatten(MotorOnBench(), prune_states=False).states) == 3
    assert (
        "motor.rotor.phi"
        in flatten(MotorOnBench()).metadata["equations"][
            "pruned states (no output depends on them)"
        ]
    )


class Bridge(Component):
    """Wheatstone bridge: a linear algebraic loop over the node potentials and currents."""

    R = (100.0, 220.0, 150.0, 330.0, 47.0)

    def build(self):
        from mbd.models.library.electrical import CurrentSensor, Resistor

        self.u = RealInput("V")
        self.i_bridge = RealOutput("A")
        self.src = VoltageSource()
        self.gnd = Ground()
        self.r = [self.add(f"r{k}", Resistor(R=R)) for k, R in enumerate(self.R)]
        self.amp = CurrentSensor()
        a, b = self.r[0], self.r[1]  # top -> left/right nodes
        c, d = self.r[2], self.r[3]  # left/right nodes -> ground
        self.connect(self.u, self.src.u)
        self.connect(self.src.p, a.p)
        self.connect(self.src.p, b.p)
        self.connect(a.n, c.p)
        self.connect(b.n, d.p)
        self.connect(c.n, self.src.n)
        self.connect(d.n, self.src.n)
        self.connect(self.src.n, self.gnd.p)
        self.connect(a.n, self.amp.p)  # left node -> ammeter -> r4 -> right node
        self.connect(self.amp.n, self.r[4].p)
        self.connect(self.r[4].n, b.n)
        self.connect(self.amp.i_meas, self.i_bridge)


def test_linear_algebraic_loop_is_solved_symbolically_like_nodal_analysis():
    sys = flatten(Bridge())
    assert sys.states == () and sys.metadata["equations"]["algebraic loops"]
    R1, R2, R3, R4, R5 = Bridge.R
    G = np.array([[1 / R1 + 1 / R3 + 1 / R5, -1 / R5], [-1 / R5, 1 / R2 + 1 / R4 + 1 / R5]])
    for u in (1.0, -3.5, 12.0):
        vl, vr = np.linalg.solve(G, [u / R1, u / R2])
        i = float(sys.g([], [u], sys.p0)[0])
        assert i == pytest.approx((vl - vr) / R5, rel=1e-13)


class Pendulum(Component):
    """Cartesian pendulum: index 3 with a nonlinear constraint (needs a Newton solve)."""

    def build(self):
        x, y = self.variable("x", start=1.0), self.variable("y")
        vx, vy, lam = self.variable("vx"), self.variable("vy"), self.variable("lam")
        self.equation(der(x) == vx)
        self.equation(der(y) == vy)
        self.equation(der(vx) == -lam * x)
        self.equation(der(vy) == -lam * y - 9.81)
        self.equation(x**2 + y**2 == 1.0)


def test_nonlinear_constraint_after_index_reduction_is_torn():
    """x from x**2 + y**2 = 1 by Newton's method (mbd.models.tearing): the constraint holds
    along the run and the energy 1/2 |v|**2 + g y is conserved (RK4 at 1 ms).  The run
    stops before the lowest point, where x = 0 is a double root in the state y chosen
    (the static state selection's limit, not the loop's)."""
    system = flatten(Pendulum(), outputs=["x", "der(x)"])
    assert system.metadata.nonlinear_loops == (("x",),)
    assert system.continuous.state_names == ("y", "der_y")
    res = simulate(system, 0.4, dt=1e-3, x0={"y": -0.6, "der_y": 0.0})
    x, vx, y, vy = res["x"], res["der_x"], res["y"], res["der_y"]
    assert x**2 + y**2 == pytest.approx(1.0, abs=1e-12)
    energy = 0.5 * (vx**2 + vy**2) + 9.81 * y
    assert energy == pytest.approx(energy[0], abs=1e-9)
    assert y.min() < -0.6 - 0.3  # it swings


class RigidPair(Component):
    """Two inertias connected flange to flange: after alias elimination an index-2 pair."""

    def build(self):
        self.tau = RealInput("N.m")
        self.src = TorqueSource()
        self.J1 = Inertia(J=1.0)
        self.J2 = Inertia(J=3.0)
        self.d = Damper(d=2.0)
        self.fix = Fixed()
        self.connect(self.tau, self.src.tau)
        self.connect(self.src.flange, self.J1.flange_a)
        self.connect(self.J1.flange_b, self.J2.flange_a)
        self.connect(self.J2.flange_b, self.d.flange_b)
        self.connect(self.fix.flange, self.d.flange_a)


def test_directly_connected_inertias_add_up():
    sys = flatten(RigidPair(), outputs=["J1.w", "J2.w"], prune_states=False)
    assert len(sys.states) == 2
    lin = sys.linearize()
    assert np.allclose(np.linalg.eigvals(lin.A), [0.0, -2.0 / 4.0]) or np.allclose(
        np.linalg.eigvals(lin.A), [-2.0 / 4.0, 0.0]
    )
    w = control.ss2tf(lin[sys.output_names.index("J1_w"), 0])
    assert control.evalfr(w, 1j) == pytest.approx(1 / (4.0 * 1j + 2.0), rel=1e-12)


class TwoGears(Component):
    """J1 -gear 2:1- J2 -gear 3:1- J3 on a spring: three rigidly coupled bodies."""

    def build(self):
        self.tau = RealInput("N.m")
        self.src = TorqueSource()
        self.J1, self.J2, self.J3 = Inertia(J=1.0), Inertia(J=3.0), Inertia(J=5.0)
        self.g1, self.g2 = IdealGear(ratio=2.0), IdealGear(ratio=3.0)
        self.c = Spring(c=7.0)
        self.fix = Fixed()
        self.connect(self.tau, self.src.tau)
        self.connect(self.src.flange, self.J1.flange_a)
        self.connect(self.J1.flange_b, self.g1.flange_a)
        self.connect(self.g1.flange_b, self.J2.flange_a)
        self.connect(self.J2.flange_b, self.g2.flange_a)
        self.connect(self.g2.flange_b, self.J3.flange_a)
        self.connect(self.J3.flange_b, self.c.flange_b)
        self.connect(self.fix.flange, self.c.flange_a)


def test_gears_in_series_reflect_inertia_with_the_squared_ratios():
    sys = flatten(TwoGears(), outputs=["J3.phi"], prune_states=False)
    assert len(sys.states) == 2
    J_eff = 5.0 + 3.0**2 * 3.0 + (2.0 * 3.0) ** 2 * 1.0  # seen from J3
    eig = np.linalg.eigvals(sys.linearize().A)
    assert np.allclose(sorted(eig.imag), [-np.sqrt(7.0 / J_eff), np.sqrt(7.0 / J_eff)])
    assert np.allclose(eig.real, 0.0)


def test_state_select_chooses_which_body_keeps_the_states():
    default = flatten(GearTrain(), outputs=["J1.w"], prune_states=False)
    assert [s.name for s in default.states] == ["J2_phi", "J2_w"]
    model = GearTrain(**{"J1.phi": {"state_select": "prefer"}, "J1.w": {"state_select": "prefer"}})
    sys = flatten(model, outputs=["J1.w"], prune_states=False)
    assert [s.name for s in sys.states] == ["J1_phi", "J1_w"]
    # same dynamics seen from the motor side: w1 = r w2
    G = control.ss2tf(sys.linearize()[0, 0])
    assert control.evalfr(G, 2j) == pytest.approx(5.0 * 5.0 / (2.25 * 2j + 0.3), rel=1e-12)


class SteadyLag(Component):
    """A first-order lag that starts in steady state for its input's start value."""

    def build(self):
        from mbd.models.library.blocks import FirstOrder

        self.u = RealInput(start=2.0)
        self.y = RealOutput()
        self.lag = FirstOrder(k=3.0, T=0.5)
        self.connect(self.u, self.lag.u)
        self.connect(self.lag.y, self.y)
        self.initial_equation(der(self.lag.x) == 0)


def test_initial_equation_gives_a_steady_start():
    sys = flatten(SteadyLag())
    assert sys.states[0].start == pytest.approx(6.0, rel=1e-12)
    assert "(initial equation)" in sys.metadata["equations"]["initial"][0]
    res = simulate(sys, 0.5, dt=1e-2)
    assert np.allclose(res["y"], 6.0, rtol=1e-12)
    from mbd.models.errors import InitializationError

    with pytest.raises(InitializationError, match="initial equation"):
        flatten(SteadyLag(**{"lag.x": 1.0}))  # a fixed start that contradicts it
