"""Rigorous interval enclosures with mpmath's interval arithmetic (``mpmath.iv``).

Theory and sources: docs/THEORY.md §13.9.

``mpmath.iv`` rounds every endpoint outwards, so an interval computed from intervals
contains every value of the exact expression over them (R. E. Moore, R. B. Kearfott and
M. J. Cloud, *Introduction to Interval Analysis*, SIAM 2009, Ch. 2-5: the fundamental
theorem of interval arithmetic).  The certificates use it where exact rationals cannot
go: coefficients that are not polynomials with rational coefficients (``sqrt(q)``,
``pi q``), the region's irrational numbers (``sqrt(1 - zeta**2)``), the modulus of a
complex number.

:func:`enclose` walks a SymPy expression (the form in which :mod:`mbd.expressions`
hands the user's text on, and in which :func:`~mbd.analysis.polynomial.from_system`
builds a closed loop) with intervals for its symbols.  It knows the operations of the
expression grammar: ``+ - * /``, integer and rational powers, ``sqrt exp log sin cos tan
asin acos atan sinh cosh tanh`` and the constants ``pi`` and ``e``; anything else raises
:class:`NotEnclosable`, and so does a value outside a function's domain (``sqrt`` of an
interval reaching below 0), so no enclosure is ever guessed.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping
from fractions import Fraction
from typing import Any

import sympy as sp
from mpmath import iv, libmp

from mbd.errors import MbdError
from mbd.expressions import as_sympy

__all__ = ["NotEnclosable", "bounds", "enclose", "interval", "precision", "to_fraction"]

#: An ``mpmath.iv`` interval (``mpmath.ctx_iv.ivmpf``; its type is not public).
Interval = Any

#: Working precision (bits) of the enclosures: far beyond a double, so the widths that
#: the certificates see come from the parameters, not from the rounding.
PRECISION = 160


class NotEnclosable(MbdError, ValueError):
    """An expression that has no rigorous enclosure here (an unknown operation, or an
    argument outside the domain of a function)."""


@contextlib.contextmanager
def precision(bits: int = PRECISION) -> Iterator[None]:
    """Run with ``mpmath.iv`` at ``bits`` of precision (restored afterwards)."""
    old = iv.prec
    iv.prec = bits
    try:
        yield
    finally:
        iv.prec = old


def interval(lo: Fraction | int | float, hi: Fraction | int | float | None = None) -> Interval:
    """The interval ``[lo, hi]`` (``[lo, lo]`` by default) enclosing the rationals,
    rounded outwards."""
    hi = lo if hi is None else hi
    a = Fraction(lo)
    b = Fraction(hi)
    low = iv.mpf(a.numerator) / a.denominator
    high = low if b == a else iv.mpf(b.numerator) / b.denominator
    return iv.mpf([low.a, high.b])


#: Binary exponents beyond this are treated as infinite: a rational with a
#: 2**65536 numerator is no use to a certificate and would cost memory to build.
MAX_EXPONENT = 1 << 16


def _fraction(mpf_tuple) -> Fraction | None:
    sign, man, exp, bits = mpf_tuple
    if not man:
        return Fraction(0) if mpf_tuple == libmp.fzero else None  # inf, nan
    if abs(exp) > MAX_EXPONENT or abs(exp + bits) > MAX_EXPONENT:
        return None
    value = Fraction(man) * (Fraction(2) ** exp)
    return -value if sign else value


def to_fraction(x: Any) -> Fraction:
    """A finite ``mpmath.mpf`` as the exact rational it is."""
    value = _fraction(x._mpf_)
    if value is None:
        raise NotEnclosable(f"{x} is not a finite number, so it has no exact rational value")
    return value


def bounds(x: Interval) -> tuple[Fraction, Fraction] | None:
    """The endpoints of an ``mpmath.iv`` interval as exact rationals (``None`` if one is
    infinite or not a number)."""
    a, b = x._mpi_
    lo, hi = _fraction(a), _fraction(b)
    if lo is None or hi is None:
        return None
    return lo, hi


def _atan(x):
    return iv.atan2(x, iv.mpf(1))


def _asin(x):
    return iv.atan2(x, iv.sqrt(1 - x * x))


def _acos(x):
    return iv.atan2(iv.sqrt(1 - x * x), x)


def _sinh(x):
    return (iv.exp(x) - iv.exp(-x)) / 2


def _cosh(x):
    return (iv.exp(x) + iv.exp(-x)) / 2


def _tanh(x):
    return 1 - 2 / (iv.exp(2 * x) + 1)


_FUNCTIONS = {
    sp.exp: lambda x: iv.exp(x),
    sp.log: lambda x: iv.ln(x),
    sp.sin: lambda x: iv.sin(x),
    sp.cos: lambda x: iv.cos(x),
    sp.tan: lambda x: iv.tan(x),
    sp.atan: _atan,
    sp.asin: _asin,
    sp.acos: _acos,
    sp.sinh: _sinh,
    sp.cosh: _cosh,
    sp.tanh: _tanh,
}


def enclose(expr: sp.Expr, env: Mapping[sp.Symbol, Interval]) -> Interval:
    """An ``mpmath.iv`` interval containing every value of ``expr`` when its symbols range
    over the intervals ``env`` (call inside :func:`precision`).

    Raises
    ------
    NotEnclosable
        An operation without an enclosure here, or an argument outside its domain.
    """
    try:
        return _walk(as_sympy(expr), env)
    except (libmp.ComplexResult, ZeroDivisionError, ValueError) as exc:
        if isinstance(exc, NotEnclosable):
            raise
        raise NotEnclosable(f"{expr}: {exc}") from None


def _walk(e: sp.Expr, env):
    if e.is_Symbol:
        if e not in env:
            raise NotEnclosable(f"no interval for {e}")
        return env[e]
    if e.is_Rational:
        return interval(Fraction(int(e.p), int(e.q)))
    if e.is_Float:
        r = sp.Rational(e)
        return interval(Fraction(int(r.p), int(r.q)))
    if e is sp.pi:
        return iv.pi
    if e is sp.E:
        return iv.e
    if e.is_Add:
        total = iv.mpf(0)
        for a in e.args:
            total = total + _walk(a, env)
        return total
    if e.is_Mul:
        prod = iv.mpf(1)
        for a in e.args:
            prod = prod * _walk(a, env)
        return prod
    if e.is_Pow:
        base, ex = e.args
        if ex.is_Integer:
            b = _walk(base, env)
            k = int(ex)
            return b**k if k >= 0 else 1 / (b ** (-k))
        if ex.is_Rational:
            b = _walk(base, env)
            root = iv.sqrt(b) if ex.q == 2 else iv.exp(iv.ln(b) / int(ex.q))
            k = int(ex.p)
            return root**k if k >= 0 else 1 / (root ** (-k))
        if base is sp.E:
            return iv.exp(_walk(ex, env))
        raise NotEnclosable(f"power {e} with a non-rational exponent")
    fn = _FUNCTIONS.get(e.func)
    if fn is not None and len(e.args) == 1:
        return fn(_walk(e.args[0], env))
    raise NotEnclosable(f"no interval enclosure for {e.func.__name__}")
