"""The Component API: declarations, modifiers, bindings, der(), paths and the IR it yields."""

import casadi as ca
import numpy as np
import pytest

from mbd.models import Component, RealInput, RealOutput, der, flatten
from mbd.models.component import Variable, lookup
from mbd.models.errors import DeclarationError
from mbd.models.flatten import ir_name
from mbd.models.library.blocks import DiscretePI, FirstOrder
from mbd.models.library.electrical import DCMotor
from mbd.models.library.rotational import Fixed, Inertia, Spring
from mbd.simulation import simulate


class Pendulum1D(Component):
    """A small test component: a torsional pendulum with a parameter bound from outside."""

    def build(self):
        stiffness = self.parameter("stiffness", 10.0, "N.m/rad", "spring rate")
        self.body = Inertia(J=0.5)
        self.spring = Spring(c=stiffness)
        self.fix = Fixed()
        self.connect(self.fix.flange, self.spring.flange_a)
        self.connect(self.spring.flange_b, self.body.flange_a)


def test_modifiers_reach_parameters_and_start_values():
    m = Pendulum1D(**{"body.J": 2.0, "body.phi": 0.4, "body.w": {"start": 1.0, "fixed": False}})
    assert m.body.parameters["J"].value == 2.0
    phi, w = m.body.variables["phi"], m.body.variables["w"]
    assert (phi.start, phi.fixed) == (0.4, True)
    assert (w.start, w.fixed) == (1.0, False)


def test_parameter_ranges_units_and_tunable_flag_reach_the_ir():
    m = Pendulum1D(
        stiffness={"value": 12.0, "min": 10.0, "max": 14.0},
        **{"body.J": {"value": 0.5, "tunable": False}},
    )
    sys = flatten(m, outputs=["body.phi"])
    k = sys.parameter("stiffness")
    assert (k.value, k.min, k.max, k.unit, k.uncertain) == (12.0, 10.0, 14.0, "N.m/rad", True)
    J = sys.parameter("body_J")
    assert (J.tunable, J.uncertain, J.unit) == (False, False, "kg.m2")
    # the spring's own stiffness is bound to the enclosing parameter: not in the IR
    assert "spring_c" not in sys.parameter_names
    x = ca.SX.sym("x", 2)
    p = sys.parameter_vector({"stiffness": 8.0, "body_J": 2.0})
    A = np.array(ca.Function("A", [x], [ca.jacobian(sys.f(x, [], p), x)])([0, 0]))
    assert np.allclose(sorted(np.linalg.eigvals(A).imag), [-2.0, 2.0])  # sqrt(8 / 2)


def test_bound_parameters_follow_the_enclosing_one():
    sys = flatten(DCMotorBench())
    assert [p for p in sys.parameter_names if p.startswith("motor_")] == [
        "motor_R", "motor_L", "motor_k", "motor_J", "motor_b", "motor_housing_phi0",
    ]  # fmt: skip
    a = sys.linearize(params={"motor_R": 1.0}).A
    b = sys.linearize(params={"motor_R": 3.0}).A
    i = sys.continuous.state_names.index("motor_inductor_i")
    assert a[i, i] / b[i, i] == pytest.approx(1.0 / 3.0)


class DCMotorBench(Component):
    def build(self):
        from mbd.models.library.electrical import Ground, VoltageSource

        self.u = RealInput("V")
        self.src = VoltageSource()
        self.gnd = Ground()
        self.motor = DCMotor()
        self.connect(self.u, self.src.u)
        self.connect(self.src.p, self.motor.p)
        self.connect(self.src.n, self.motor.n)
        self.connect(self.src.n, self.gnd.p)


def test_der_applies_the_chain_rule_and_knows_parameters():
    class Two(Component):
        def build(self):
            self.x = self.variable("x")
            self.y = self.variable("y")
            self.k = self.parameter("k", 2.0)

    c = Two()
    dx, dy = der(c.x), der(c.y)
    assert lookup(dx).order == 1 and lookup(dx).base is lookup(c.x)
    expr = der(c.k * c.x * ca.sin(c.y))
    ref = c.k * dx * ca.sin(c.y) + c.k * c.x * ca.cos(c.y) * dy
    f = ca.Function("f", [c.x, c.y, dx, dy, c.k], [expr - ref])
    assert float(f(0.3, 1.1, -0.7, 2.0, 2.0)) == pytest.approx(0.0, abs=1e-15)
    assert float(ca.evalf(der(c.k))) == 0.0
    assert lookup(der(dx)).order == 2
    with pytest.raises(DeclarationError, match="neither a variable nor a parameter"):
        der(ca.SX.sym("stray") * c.x)


def test_paths_names_and_tree():
    m = Pendulum1D()
    assert isinstance(lookup(m.body.flange_a.phi), Variable)
    assert lookup(m.body.flange_a.phi).path == "body.flange_a.phi"
    assert lookup(der(m.body.phi)).path == "der(body.phi)"
    assert ir_name("der(body.phi)") == "der_body_phi"
    assert [c.path for c in m.walk()][:3] == ["", "body", "body.flange_a"]
    assert m.spring.parent is m and m.spring.name == "spring"


def test_components_added_in_a_loop_and_name_clashes():
    class Chain(Component):
        def build(self):
            prev = None
            for k in range(3):
                body = self.add(f"J{k}", Inertia())
                if prev is not None:
                    spring = self.add(f"c{k}", Spring())
                    self.connect(prev.flange_b, spring.flange_a)
                    self.connect(spring.flange_b, body.flange_a)
                prev = body

    sys = flatten(Chain(), outputs=["J2.phi"], prune_states=False)
    assert len(sys.states) == 6

    class Clash(Component):
        def build(self):
            self.a = Inertia()
            self.add("a", Inertia())

    with pytest.raises(DeclarationError, match="declared twice"):
        Clash()

    class Ambiguous(Component):
        def build(self):
            self.a_b = Inertia()
            self.a = Component()
            self.a.add("b_phi", Inertia())  # a.b_phi.* vs a_b.phi: distinct paths, one IR name
            self.variable("a_b_phi")
            self.equation(self.a_b_phi == 0)

    with pytest.raises(DeclarationError, match="both become the IR name"):
        flatten(Ambiguous(), outputs=["a_b.phi"])


def test_equation_forms_are_equivalent():
    class Forms(Component):
        def __init__(self, form, **kw):
            self.form = form
            super().__init__(**kw)

        def build(self):
            self.y = RealOutput()
            x = self.variable("x", start=1.0, fixed=True)
            if self.form == 0:
                self.equation(der(x) == -2 * x)
            elif self.form == 1:
                self.equation(der(x), -2 * x)
            else:
                self.equation(der(x) + 2 * x)
            self.equation(self.y.s == x)

    outs = [simulate(flatten(Forms(k)), 0.5, dt=0.01)["y"] for k in range(3)]
    assert np.array_equal(outs[0], outs[1]) and np.array_equal(outs[0], outs[2])
    assert outs[0][-1] == pytest.approx(np.exp(-1.0), rel=1e-8)  # RK4, h lambda = 0.02


def test_sampled_components_and_crossing_signals():
    class Loop(Component):
        def build(self):
            self.r = RealInput()
            self.pi = DiscretePI(0.05, k=1.0, Ti=0.2)
            self.plant = FirstOrder(T=0.5)
            self.y = RealOutput()
            self.connect(self.r, self.pi.r)
            self.connect(self.plant.y, self.pi.y_m)
            self.connect(self.pi.u, self.plant.u)
            self.connect(self.plant.y, self.y)

    m = Loop()
    assert m.pi.sample_period == 0.05 and m.pi.r.sample_period == 0.05
    assert m.plant.sample_period is None
    sys = flatten(m)
    assert sys.discrete.Ts == 0.05
    assert sys.discrete.input_names == ("r", "plant_y")  # sampled plant output
    assert sys.discrete.output_names == ("pi_u",)  # held controller output
    assert "pi_u" in sys.continuous.input_names and "plant_y" in sys.continuous.output_names
    assert [s.name for s in sys.inputs] == ["r"] and sys.output_names == ("y",)
    counts = sys.metadata["equation_counts"]
    assert counts["discrete states"] == 1 and counts["states"] == 1
    assert any(line.startswith("pi.x_i+ =") for line in sys.metadata["equations"]["discrete"])


def test_reserved_names_are_refused():
    class Shadow(Component):
        def build(self):
            self.variable("path")

    with pytest.raises(DeclarationError, match="'path' is reserved"):
        Shadow()
