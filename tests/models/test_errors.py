"""Each modeling error raises its own exception, naming the component path."""

import pytest

from mbd.models import Component, RealInput, RealOutput, der, flatten
from mbd.models.errors import (
    DeclarationError,
    IncompatibleConnectors,
    InitializationError,
    ModelingError,
    MultirateError,
    NonlinearLoop,
    StructurallySingular,
    UnbalancedModel,
    UnconnectedInput,
    UnitMismatch,
    UnknownModifier,
)
from mbd.models.library.blocks import DiscretePI, FirstOrder, Gain
from mbd.models.library.electrical import DCMotor, Ground, Resistor
from mbd.models.library.rotational import Fixed, IdealGear, Inertia, TorqueSource
from mbd.system import ModelError


class OverConstrainedInertia(Inertia):
    def build(self):
        super().build()
        self.equation(self.w == 1.0)


class Shaft(Component):
    def __init__(self, part, **kw):
        self.part = part
        super().__init__(**kw)

    def build(self):
        self.body = self.part()
        self.fix = Fixed()
        self.connect(self.fix.flange, self.body.flange_a)


def test_every_error_is_a_model_error():
    assert issubclass(ModelingError, ModelError)
    assert issubclass(UnitMismatch, IncompatibleConnectors)


def test_surplus_equation_is_listed_with_its_component():
    with pytest.raises(UnbalancedModel, match=r"surplus equations") as err:
        flatten(Shaft(OverConstrainedInertia))
    assert "body.w = 1" in str(err.value)
    assert "OverConstrainedInertia 'shaft.body'" in str(err.value)


class FreeVariable(Inertia):
    def build(self):
        super().build()
        self.variable("spare", "rad")


def test_variable_without_equation_is_listed():
    with pytest.raises(UnbalancedModel, match=r"variables without an equation") as err:
        flatten(Shaft(FreeVariable))
    assert "body.spare" in str(err.value)


class Singular(Component):
    def build(self):
        x = self.variable("x")
        self.variable("y")
        self.equation(x == 1.0)
        self.equation(2 * x == 3.0)


def test_structurally_singular_names_the_equations():
    with pytest.raises(StructurallySingular, match="structurally singular") as err:
        flatten(Singular(), "singular")
    assert "(2.*x) = 3" in str(err.value) and "no equation is left for: y" in str(err.value)


def test_unknown_parameter_in_a_modifier():
    with pytest.raises(UnknownModifier, match=r"Inertia has no parameter or variable 'Jx'"):
        Inertia(Jx=1.0)
    with pytest.raises(UnknownModifier, match=r"rotor") as err:
        DCMotor(**{"rotor.Jx": 1.0})
    assert "'Jx'" in str(err.value) and "J, " in str(err.value)
    with pytest.raises(UnknownModifier, match=r"no sub-component 'rotr'"):
        DCMotor(**{"rotr.J": 1.0})


class MixedUp(Component):
    def build(self):
        self.body = Inertia()
        self.r = Resistor()
        self.connect(self.body.flange_a, self.r.p)


def test_incompatible_connectors_name_both_paths():
    with pytest.raises(IncompatibleConnectors, match=r"RotationalFlange .* Pin") as err:
        flatten(MixedUp(), "mixed")
    assert "mixed.body.flange_a" in str(err.value) and "mixed.r.p" in str(err.value)


class WrongUnits(Component):
    def build(self):
        self.a = RealInput("rad")
        self.g = Gain(unit_in="V")
        self.y = RealOutput()
        self.connect(self.a, self.g.u)
        self.connect(self.g.y, self.y)


def test_unit_mismatch_in_a_connect():
    with pytest.raises(UnitMismatch, match=r"unit 'rad' of wrong\.a differs from unit 'V'"):
        flatten(WrongUnits(), "wrong")


class Undriven(Component):
    def build(self):
        self.src = TorqueSource()
        self.body = Inertia()
        self.connect(self.src.flange, self.body.flange_a)


def test_required_input_left_unconnected():
    with pytest.raises(UnconnectedInput, match=r"input 'undriven\.src\.tau' of TorqueSource"):
        flatten(Undriven(), "undriven")


class DenseLoop(Component):
    """Nine equations, each nonlinear in all nine unknowns: more tearing variables than
    mbd.models.tearing unrolls Newton's method for."""

    def build(self):
        xs = [self.variable(f"x{k}") for k in range(9)]
        self.y = RealOutput()
        squares = sum(x**2 for x in xs)
        for k, x in enumerate(xs):
            self.equation(x**3 + squares == k)
        self.equation(self.y.s == xs[0])


def test_nonlinear_algebraic_loop():
    with pytest.raises(NonlinearLoop, match=r"algebraic loop in x0, .* cannot be torn"):
        flatten(DenseLoop())


class Rigid(Component):
    def build(self):
        self.J1 = Inertia()
        self.gear = IdealGear(ratio=2.0)
        self.J2 = Inertia()
        self.connect(self.J1.flange_b, self.gear.flange_a)
        self.connect(self.gear.flange_b, self.J2.flange_a)


def test_contradicting_fixed_start_values():
    model = Rigid(**{"J1.phi": 1.0, "J2.phi": 1.0})  # but J1.phi = 2 J2.phi
    with pytest.raises(InitializationError, match=r"J\d\.phi = 1"):
        flatten(model, outputs=["J2.w"], prune_states=False)


class TwoRates(Component):
    def build(self):
        self.r = RealInput()
        self.a = DiscretePI(0.01)
        self.b = DiscretePI(0.01 * 2**0.5)  # no whole multiple of a common base period
        self.plant = FirstOrder()
        for c in (self.a, self.b):
            self.connect(self.r, c.r)
            self.connect(self.plant.y, c.y_m)
        self.connect(self.a.u, self.plant.u)


def test_two_sample_periods_without_a_common_base():
    with pytest.raises(
        MultirateError, match=r"0\.0141421356237 s of 'b' and the sample period 0\.01 s of 'a'"
    ):
        flatten(TwoRates())


class TwoSources(Component):
    def build(self):
        self.g1, self.g2, self.g3 = Gain(), Gain(), Gain()
        self.u = RealInput()
        self.connect(self.u, self.g1.u)
        self.connect(self.u, self.g2.u)
        self.connect(self.g1.y, self.g3.u)
        self.connect(self.g2.y, self.g3.u)


def test_an_input_driven_twice():
    with pytest.raises(IncompatibleConnectors, match=r"several sources .*g1\.y.*g2\.y"):
        flatten(TwoSources())


def test_declaration_errors():
    class Twice(Component):
        def build(self):
            self.variable("x")
            self.parameter("x", 1.0)

    with pytest.raises(DeclarationError, match="'x' is declared twice"):
        Twice()

    class BoolEquation(Component):
        def build(self):
            self.equation(1.0 == 2.0)

    with pytest.raises(DeclarationError, match="Python bool"):
        BoolEquation()

    class DerInSampled(Component):
        def build(self):
            self.sample(0.1)
            x = self.variable("x")
            self.equation(der(x) == 1.0)

    with pytest.raises(DeclarationError, match="der\\(\\) in a sampled component"):
        flatten(DerInSampled())

    class FarConnect(Component):
        def build(self):
            self.m = DCMotor()
            self.g = Ground()
            self.connect(self.m.resistor.p, self.g.p)

    with pytest.raises(DeclarationError, match="not a connector of this component"):
        FarConnect()


class PositionDriver(Component):
    """Imposes the position of its flange from an input (the force is what it takes)."""

    def build(self):
        from mbd.models.connectors import TranslationalFlange

        self.s_ref = RealInput("m")
        self.flange = TranslationalFlange()
        self.equation(self.flange.s == self.s_ref.s)


class PrescribedPosition(Component):
    def build(self):
        from mbd.models.library.translational import Mass

        self.s_ref = RealInput("m")
        self.driver = PositionDriver()
        self.body = Mass()
        self.connect(self.s_ref, self.driver.s_ref)
        self.connect(self.driver.flange, self.body.flange_a)


def test_index_reduction_that_needs_an_input_derivative():
    with pytest.raises(StructurallySingular, match=r"time derivative of input 's_ref'"):
        flatten(PrescribedPosition(), outputs=["body.v"])


def test_unknown_output_path():
    with pytest.raises(DeclarationError, match=r"no variable 'J3\.w' to output"):
        flatten(Rigid(), outputs=["J3.w"])


def test_an_input_with_a_default_may_stay_unconnected():
    class Optional(Component):
        def build(self):
            self.g = Gain(k=3.0)
            self.g.u.default = 2.0  # as if declared RealInput(default=2.0)
            self.y = RealOutput()
            self.connect(self.g.y, self.y)

    sys = flatten(Optional())
    assert sys.inputs == () and float(sys.g([], [], sys.p0)[0]) == 6.0
