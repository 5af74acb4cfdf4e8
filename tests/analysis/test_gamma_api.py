"""The Gamma modules declare their public surface and document it."""

import importlib
import inspect

import pytest

MODULES = [
    "mbd.analysis.routh",
    "mbd.analysis.regions",
    "mbd.analysis.polynomial",
    "mbd.analysis.box",
    "mbd.analysis.sweep",
    "mbd.analysis.boundary",
    "mbd.analysis.kharitonov",
    "mbd.analysis.zero_exclusion",
    "mbd.analysis.bernstein",
    "mbd.analysis.certificate",
    "mbd.analysis.margin",
    "mbd.analysis.exact",
    "mbd.analysis.exact_cover",
    "mbd.analysis.intervals",
    "mbd.analysis.witness",
    "mbd.analysis.gamma",
    "mbd.analysis.gamma_plots",
    "mbd.models.gamma_examples",
    "mbd.gamma_cli",
]


@pytest.mark.parametrize("name", MODULES)
def test_module_docstring_all_and_documented_public_names(name):
    module = importlib.import_module(name)
    assert module.__doc__ and len(module.__doc__.strip()) > 40
    assert module.__all__
    for public in module.__all__:
        obj = getattr(module, public)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert inspect.getdoc(obj), f"{name}.{public} has no docstring"
        if inspect.isfunction(obj):
            hints = obj.__annotations__
            assert "return" in hints, f"{name}.{public} has no return type hint"


def test_errors_are_of_the_family_and_value_errors():
    from mbd.analysis.box import BoxError
    from mbd.analysis.gamma import CostError
    from mbd.analysis.gamma_plots import PlotError
    from mbd.analysis.polynomial import NotAPolynomial, UnknownSymbol
    from mbd.analysis.regions import RegionError
    from mbd.errors import MbdError

    for err in (
        BoxError,
        CostError,
        PlotError,
        NotAPolynomial,
        UnknownSymbol,
        RegionError,
    ):
        assert issubclass(err, MbdError) and issubclass(err, ValueError)
