"""Units: equal quantities written differently parse to the same SI exponents, and every FMU
writes them in one spelling, the Modelica unit-string grammar."""

from __future__ import annotations

import math
import re

import pytest

from mbd.codegen.fmu.units import base_unit, modelica_unit


@pytest.mark.parametrize(
    "a, b",
    [
        ("N m", "J"),
        ("N.m", "kg m^2/s^2"),
        ("V A", "W"),
        ("V/A", "Ohm"),
        ("Ohm s", "H"),
        ("s/Ohm", "F"),
        ("A s", "C"),
        ("N/m2", "Pa"),
        ("1/s", "Hz"),
        ("m/s2", "m/s/s"),
        ("kg.m2", "kg m^2"),
        ("N.m/A", "V.s"),
        ("V/(rad.s)", "V/rad/s"),
    ],
)
def test_equivalent_units_have_equal_base_units(a, b):
    assert base_unit(a) == base_unit(b) is not None


def test_factors_and_failures():
    assert math.isclose(base_unit("km/h")["factor"], 1000 / 3600)
    assert math.isclose(base_unit("deg")["factor"], math.pi / 180)
    assert base_unit("mm") == {"m": 1, "factor": 1e-3}
    assert base_unit("1") == {}
    assert base_unit("") is None
    assert base_unit("furlong") is None
    assert base_unit("m/(s") is None


@pytest.mark.parametrize(
    "written, spelled",
    [
        ("N m", "N.m"),
        ("N m s/rad", "N.m.s/rad"),
        ("kg m^2", "kg.m2"),
        ("m/s^2", "m/s2"),
        ("m/s/s", "m/s2"),
        ("ohm", "Ohm"),
        ("V/rad/s", "V/(rad.s)"),
        ("1/m^2", "1/m2"),
        ("kg m^-2", "kg/m2"),
        ("rad.s/s", "rad"),
        ("µm", "um"),
        ("N.m/A", "N.m/A"),
        ("1", "1"),
    ],
)
def test_units_are_written_in_modelica_spelling(written, spelled):
    assert modelica_unit(written) == spelled
    assert base_unit(spelled) == base_unit(written) is not None


def test_an_unparsable_unit_stays_as_written():
    assert modelica_unit(" furlong/fortnight ") == "furlong/fortnight"


# The unit-string grammar of the Modelica Language Specification 3.6, section 19.1 (FMI's
# unit names follow it), one level of parentheses deep, written here from the grammar:
#   unit_expression = unit_numerator ["/" unit_denominator]
#   unit_numerator = "1" | unit_factors | "(" unit_expression ")"
#   unit_denominator = unit_factor | "(" unit_expression ")"
#   unit_factors = unit_factor ["." unit_factors];  unit_factor = unit_operand [exponent]
_FACTOR = r"[A-Za-z]+(?:[+-]?[0-9]+)?"
_FACTORS = rf"{_FACTOR}(?:\.{_FACTOR})*"
_INNER = rf"(?:1|{_FACTORS})(?:/{_FACTOR})?"
_GRAMMAR = re.compile(rf"(?:1|{_FACTORS}|\({_INNER}\))(?:/(?:{_FACTOR}|\({_INNER}\)))?")
# SI and Modelica symbols (SI Brochure, 9th ed., tables 2 and 4; MSL Modelica.Units.SI)
_SYMBOLS = {
    "m", "g", "s", "A", "K", "mol", "cd", "rad",
    "N", "J", "W", "Pa", "Hz", "C", "V", "Ohm", "F", "H", "T", "Wb",
    "min", "h", "deg", "rev",
}  # fmt: skip
_PREFIXES = set("numckM")


def _symbol_known(symbol: str) -> bool:
    return symbol in _SYMBOLS or (symbol[0] in _PREFIXES and symbol[1:] in _SYMBOLS)


@pytest.mark.slow  # builds the variable table of every part of every library model
def test_every_library_fmu_spells_its_units_in_the_modelica_grammar():
    """Every unit of every FMU the catalog exports (plants, controllers, closed loops)
    matches the grammar and uses SI/Modelica symbols only: one spelling, not `N m`,
    `kg m^2` or `ohm`.  The catalog's MSL-backed models are left out (they need the
    MSL, and their units come from Modelica already)."""
    from mbd.catalog import CATALOG, load
    from mbd.codegen.fmu import UnsupportedFeature, variable_table
    from mbd.events import EventsNotSupported

    seen: dict[str, str] = {}
    for name in CATALOG:
        if name.startswith("msl_"):
            continue
        system = load(name)
        parts = [p for p, part in (("plant", system.continuous), ("controller", system.discrete))
                 if part is not None]  # fmt: skip
        if len(parts) == 2:
            parts.append("loop")
        for part in parts:
            try:
                table = variable_table(system, part)
            except (UnsupportedFeature, EventsNotSupported):  # a loop with events
                continue
            for v in table.declared:
                if v.unit:
                    seen.setdefault(v.unit, f"{name} {part} {v.name}")
    assert len(seen) > 20
    bad = {u: where for u, where in seen.items() if not _GRAMMAR.fullmatch(u)}
    assert not bad, bad
    unknown = {
        u: where
        for u, where in seen.items()
        if not all(_symbol_known(s) for s in re.findall(r"[A-Za-z]+", u) if s != "kg")
    }
    assert not unknown, unknown
