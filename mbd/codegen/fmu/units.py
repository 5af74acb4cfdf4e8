"""SI base-unit exponents of unit strings, for the FMU's ``<BaseUnit>`` definitions.

Unit strings as the models write them (``"N m"``, ``"N.m/A"``, ``"kg m^2"``,
``"m/s2"``, ``"V/(rad.s)"``, ``"1/m"``) are parsed into the exponents of kg, m, s, A,
K, mol, cd and rad and a factor, so that importers can check and convert units, and
written in one spelling, Modelica's (:func:`modelica_unit`).  A string that does not
parse (an unknown symbol) gets no BaseUnit: it stays a plain name.

>>> base_unit("N.m/A")
{'kg': 1, 'm': 2, 's': -2, 'A': -1}
>>> base_unit("km/h")
{'m': 1, 's': -1, 'factor': 0.2777777777777778}
"""

from __future__ import annotations

import math
import re

from mbd.errors import MbdError

__all__ = ["BASE", "base_unit", "modelica_unit"]

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

# symbol -> (exponents in BASE order, factor to SI)
_SYMBOLS: dict[str, tuple[tuple[int, ...], float]] = {
    "kg": ((1, 0, 0, 0, 0, 0, 0, 0), 1.0),
    "g": ((1, 0, 0, 0, 0, 0, 0, 0), 1e-3),
    "m": ((0, 1, 0, 0, 0, 0, 0, 0), 1.0),
    "s": ((0, 0, 1, 0, 0, 0, 0, 0), 1.0),
    "min": ((0, 0, 1, 0, 0, 0, 0, 0), 60.0),
    "h": ((0, 0, 1, 0, 0, 0, 0, 0), 3600.0),
    "A": ((0, 0, 0, 1, 0, 0, 0, 0), 1.0),
    "K": ((0, 0, 0, 0, 1, 0, 0, 0), 1.0),
    "mol": ((0, 0, 0, 0, 0, 1, 0, 0), 1.0),
    "cd": ((0, 0, 0, 0, 0, 0, 1, 0), 1.0),
    "rad": ((0, 0, 0, 0, 0, 0, 0, 1), 1.0),
    "deg": ((0, 0, 0, 0, 0, 0, 0, 1), math.pi / 180),
    "rev": ((0, 0, 0, 0, 0, 0, 0, 1), 2 * math.pi),
    "N": ((1, 1, -2, 0, 0, 0, 0, 0), 1.0),
    "J": ((1, 2, -2, 0, 0, 0, 0, 0), 1.0),
    "W": ((1, 2, -3, 0, 0, 0, 0, 0), 1.0),
    "Pa": ((1, -1, -2, 0, 0, 0, 0, 0), 1.0),
    "Hz": ((0, 0, -1, 0, 0, 0, 0, 0), 1.0),
    "C": ((0, 0, 1, 1, 0, 0, 0, 0), 1.0),
    "V": ((1, 2, -3, -1, 0, 0, 0, 0), 1.0),
    "Ohm": ((1, 2, -3, -2, 0, 0, 0, 0), 1.0),
    "ohm": ((1, 2, -3, -2, 0, 0, 0, 0), 1.0),
    "F": ((-1, -2, 4, 2, 0, 0, 0, 0), 1.0),
    "H": ((1, 2, -2, -2, 0, 0, 0, 0), 1.0),
    "T": ((1, 0, -2, -1, 0, 0, 0, 0), 1.0),
    "Wb": ((1, 2, -2, -1, 0, 0, 0, 0), 1.0),
    "1": ((0, 0, 0, 0, 0, 0, 0, 0), 1.0),
}
#: Spellings of a symbol that are not its SI one.
_SPELLING = {"ohm": "Ohm"}
_PREFIXES = {"n": 1e-9, "u": 1e-6, "µ": 1e-6, "m": 1e-3, "c": 1e-2, "k": 1e3, "M": 1e6}
_TOKEN = re.compile(r"\s*(\(|\)|/|\*|\.(?![0-9])|\^?-?[0-9]+|[A-Za-zµ]+)")


class _Unparsable(MbdError, ValueError):
    pass


def _symbol(name: str) -> tuple[list[int], float]:
    if name in _SYMBOLS:
        e, f = _SYMBOLS[name]
        return list(e), f
    if len(name) > 1 and name[0] in _PREFIXES and name[1:] in _SYMBOLS and name[1:] != "kg":
        e, f = _SYMBOLS[name[1:]]
        return list(e), f * _PREFIXES[name[0]]
    raise _Unparsable(name)


def _parse(tokens: list[str], i: int) -> tuple[list[tuple[str, int]], int]:
    """unit := term (('/' | '*' | '.' | juxtaposition) term)*, left to right, a '/'
    inverting the one term after it: the (symbol, power) factors, symbols as written."""
    factors: list[tuple[str, int]] = []
    sign = 1
    while i < len(tokens) and tokens[i] != ")":
        tok = tokens[i]
        if tok == "/":
            sign, i = -1, i + 1
            continue
        if tok in ("*", "."):
            sign, i = 1, i + 1
            continue
        if tok == "(":
            inner, i = _parse(tokens, i + 1)
            if i >= len(tokens) or tokens[i] != ")":
                raise _Unparsable("(")
            i += 1
        elif re.fullmatch(r"-?[0-9]+", tok):
            if tok != "1":
                raise _Unparsable(tok)
            inner, i = [], i + 1
        else:
            _symbol(tok)
            inner, i = [(tok, 1)], i + 1
        power = 1
        if i < len(tokens) and re.fullmatch(r"\^?-?[0-9]+", tokens[i]):
            power, i = int(tokens[i].lstrip("^")), i + 1
        factors += [(name, sign * power * p) for name, p in inner]
        sign = 1
    return factors, i


def _factors(unit: str) -> list[tuple[str, int]] | None:
    """The (symbol, power) factors of ``unit``, or None if it does not parse."""
    text = unit.strip()
    if not text:
        return None
    pos, tokens = 0, []
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if not m:
            return None
        tokens.append(m.group(1))
        pos = m.end()
    try:
        factors, i = _parse(tokens, 0)
    except _Unparsable:
        return None
    return factors if i == len(tokens) else None


def base_unit(unit: str) -> dict[str, float] | None:
    """The BaseUnit attributes of ``unit`` (non-zero exponents, ``factor`` if not 1).

    Returns None when ``unit`` does not parse.
    """
    factors = _factors(unit)
    if factors is None:
        return None
    exps, factor = [0] * len(BASE), 1.0
    for name, power in factors:
        e, f = _symbol(name)
        exps = [a + power * b for a, b in zip(exps, e)]
        factor *= f**power
    out: dict[str, float] = {b: e for b, e in zip(BASE, exps) if e}
    if not math.isclose(factor, 1.0, rel_tol=1e-15):
        out["factor"] = factor
    return out


def modelica_unit(unit: str) -> str:
    """``unit`` in the one spelling every FMU uses: the unit-string grammar of the
    Modelica Language Specification (3.6, section 19.1), which FMI's unit names follow.

    Factors are joined by ``.``, powers are written as integers after the symbol
    (``m2``, not ``m^2``), one ``/`` at most with a parenthesised denominator of several
    factors, and symbols in their SI spelling (``Ohm``, the micro prefix ``u``); equal
    symbols are combined (``m/s/s`` is ``m/s2``, ``rad.s/s`` is ``rad``).  A string
    that does not parse is returned stripped, unchanged.

    >>> modelica_unit("N m"), modelica_unit("kg m^2"), modelica_unit("ohm")
    ('N.m', 'kg.m2', 'Ohm')
    >>> modelica_unit("V/rad/s"), modelica_unit("1/m^2"), modelica_unit("rad.s/s")
    ('V/(rad.s)', '1/m2', 'rad')
    """
    factors = _factors(unit)
    if factors is None:
        return unit.strip()
    powers: dict[str, int] = {}
    for name, power in factors:
        name = _SPELLING.get(name, name)
        if name[0] == "µ":
            name = "u" + name[1:]
        powers[name] = powers.get(name, 0) + power

    def factor(name: str, power: int) -> str:
        return name if power == 1 else f"{name}{power}"

    num = [factor(n, p) for n, p in powers.items() if p > 0]
    den = [factor(n, -p) for n, p in powers.items() if p < 0]
    text = ".".join(num) or "1"
    if len(den) == 1:
        text += "/" + den[0]
    elif den:
        text += "/(" + ".".join(den) + ")"
    return text
