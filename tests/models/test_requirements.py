"""Requirements on parameters (Modelica's assert on parameters) and the modelling errors
that name the component: a condition is declared in a component, survives flattening
and serialisation in IR names, and the IR refuses values that break it."""

from __future__ import annotations

import casadi as ca
import pytest

from mbd.models import Component, RealInput, RealOutput, flatten
from mbd.models.errors import DeclarationError
from mbd.models.library.blocks import DiscretePI
from mbd.models.library.rotational import Inertia
from mbd.system import Continuous, InconsistentSystem, Parameter, Requirements, Signal, System

pytestmark = pytest.mark.hostile


class Lag(Component):
    """A first-order lag with bounds whose order the model requires."""

    def build(self):
        self.u = RealInput("")
        self.y = RealOutput("")
        T = self.parameter("T", 0.5, "s", "time constant", min=0.1, max=2.0)
        lo = self.parameter("lo", -1.0, "", "lower bound")
        hi = self.parameter("hi", 1.0, "", "upper bound")
        x = self.variable("x")
        self.require(T > 0, "a time constant is positive")
        self.require(lo <= hi, "the lower bound is not above the upper")
        from mbd.models import der

        self.equation(T * der(x) == self.u.s - x)
        self.equation(self.y.s == ca.fmin(ca.fmax(x, lo), hi))


def test_requirements_flatten_into_the_ir_in_ir_names_and_round_trip_json():
    system = flatten(Lag())
    req = system.requirements
    assert req.conditions == ("T > 0", "lo <= hi")
    again = System.from_json(system.to_json())
    assert again.requirements.conditions == req.conditions
    assert again.requirements.violated([0.5, 2.0, 1.0]) == [1]
    assert again.hash == system.hash


def test_problems_separate_impossible_values_from_values_outside_the_range():
    system = flatten(Lag())
    assert system.parameter_problems({"T": 1.0}) == ([], [])
    impossible, outside = system.parameter_problems({"T": -1.0})
    assert impossible == ["T > 0 does not hold with T = -1 (a time constant is positive)"]
    assert outside == ["T = -1 is outside its declared range [0.1, 2] s"]
    impossible, outside = system.parameter_problems({"lo": 3.0})
    assert impossible == [
        "lo <= hi does not hold with lo = 3, hi = 1 (the lower bound is not above the upper)"
    ]
    assert system.parameter_problems({"T": 5.0}) == (
        [],
        ["T = 5 is outside its declared range [0.1, 2] s"],
    )
    assert system.parameter_problems({"hi": float("nan")})[0] == ["hi = nan is not a finite number"]
    with pytest.raises(InconsistentSystem, match="has no parameter 'nope'"):
        system.parameter_problems({"nope": 1.0})


def test_the_ir_refuses_nominal_values_that_break_a_requirement():
    system = flatten(Lag())
    with pytest.raises(InconsistentSystem, match=r"lo <= hi \(the lower bound"):
        system.with_parameters(lo=5.0)
    with pytest.raises(InconsistentSystem, match="T > 0"):
        flatten(Lag(T=-0.5))


def test_a_model_built_from_equations_of_motion_declares_its_requirements():
    x, u = ca.SX.sym("x"), ca.SX.sym("u")
    m, d = ca.SX.sym("m"), ca.SX.sym("d")
    plant = Continuous.from_sx(
        states=[Signal("v")], inputs=[Signal("F")], outputs=[Signal("v")],
        x=x, u=u, p=[m, d], xdot=(u - d * x) / m, y=x,
    )  # fmt: skip
    req = Requirements.from_sx(
        [m, d], [(m > 0, "a mass is positive"), (d >= 0, "damping is not negative")], ["m", "d"]
    )
    system = System(
        "cart", parameters=[Parameter("m", 2.0), Parameter("d", 0.1)], continuous=plant,
        requirements=req,
    )  # fmt: skip
    assert system.parameter_problems({"m": 0.0})[0] == [
        "m > 0 does not hold with m = 0 (a mass is positive)"
    ]
    with pytest.raises(InconsistentSystem, match="not parameters"):
        Requirements.from_sx([m], [(x > 0, "a state")], ["m"])


def test_library_pi_requires_ordered_limits():
    class Loop(Component):
        def build(self):
            self.r, self.y_m = RealInput(""), RealInput("")
            self.u = RealOutput("")
            self.pi = DiscretePI(0.01, u_min=-1.0, u_max=1.0)
            self.connect(self.r, self.pi.r)
            self.connect(self.y_m, self.pi.y_m)
            self.connect(self.pi.u, self.u)

    system = flatten(Loop())
    assert "pi_u_min <= pi_u_max" in system.requirements.conditions
    bad, _ = system.parameter_problems({"pi_u_min": 2.0})
    assert bad and bad[0].startswith("pi_u_min <= pi_u_max does not hold")


def test_require_takes_relations_of_parameters_only():
    class Bad(Component):
        def build(self):
            x = self.variable("x")
            self.require(x > 0, "a state cannot be required")

    with pytest.raises(DeclarationError, match="uses 'x', which is not a parameter"):
        Bad()

    class NotARelation(Component):
        def build(self):
            self.require(True, "a Python bool")

    with pytest.raises(DeclarationError, match="takes one relation of parameters"):
        NotARelation()


# ------------------------------------------------------------------ modelling errors
def test_a_bad_modifier_names_the_component_path():
    class Drive(Component):
        def build(self):
            self.load = Inertia(J="heavy")

    with pytest.raises(DeclarationError, match=r"Inertia 'load' \(in Drive\): modifier J='heavy'"):
        Drive()
    with pytest.raises(DeclarationError, match=r"Inertia: modifier J=inf is not a finite"):
        Inertia(J=float("inf"))

    class Outer(Component):
        def build(self):
            self.drive = Drive2(**{"load.J": {"value": "x"}})

    class Drive2(Component):
        def build(self):
            self.load = Inertia()

    with pytest.raises(DeclarationError, match=r"Inertia 'load'.*modifier J.value='x'"):
        Outer()


def test_connecting_a_connector_to_itself_is_refused():
    class Loop(Component):
        def build(self):
            self.a = Inertia()
            self.connect(self.a.flange_a, self.a.flange_a)

    with pytest.raises(DeclarationError, match=r"connect\(a.flange_a, a.flange_a\) connects"):
        Loop()


def test_a_component_that_builds_itself_stops_with_a_named_error():
    class Fractal(Component):
        def build(self):
            self.inner = Fractal()

    with pytest.raises(DeclarationError, match="nest deeper than 64 levels.*Fractal again"):
        Fractal()

    class Chain(Component):  # a bounded self-similar structure is fine
        def __init__(self, n, **mods):
            self.n = n
            super().__init__(**mods)

        def build(self):
            self.inertia = Inertia()
            if self.n > 1:
                self.rest = Chain(self.n - 1)

    assert Chain(10).rest.rest.n == 8
