"""Characteristic polynomials with uncertain parameters, ``P(s, q) = sum a_k(q) s**k``.

Theory and sources: docs/THEORY.md §13.1.

A :class:`CharPoly` holds SymPy coefficients in the named uncertain parameters and
evaluates them vectorised with NumPy.  Three sources:

- :func:`from_expression`: a user's expression in ``s`` and the parameters (strictly
  validated: a polynomial in ``s``, only known symbols, real coefficients);
- :func:`from_transfer_function`: the denominator of a transfer function (expression or
  :class:`control.TransferFunction`);
- :func:`from_system`: the closed loop of a :class:`~mbd.system.System`, linearised at an
  operating point, ``det(s I - A(q))`` symbolic in the uncertain parameters.

Example
-------
>>> p = from_expression("(39 + 2*q1)*s^3 + 54*s^2 + (14.5 + q1)*s + 1", ["q1"])
>>> p.degree, p.coefficients(np.array([[0.5]])).tolist()
(3, [[1.0, 15.0, 54.0, 40.0]])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from mbd.analysis.exact import ExactFamily
from mbd.expressions import (
    CONSTANTS,
    FUNCTIONS,
    Expression,
    ExpressionError,
    UnknownName,
    as_sympy,
    is_identifier,
    parse,
)
from mbd.system import ModelError, System

__all__ = [
    "CharPoly",
    "NotAPolynomial",
    "PolynomialError",
    "UnknownSymbol",
    "from_expression",
    "from_system",
    "from_transfer_function",
]

S = sp.Symbol("s")


class PolynomialError(ModelError):
    """A characteristic polynomial that cannot be analysed as given."""


class UnknownSymbol(PolynomialError, LookupError):
    """An expression uses a name that is neither ``s`` nor a declared parameter."""


class NotAPolynomial(PolynomialError):
    """An expression that is not a polynomial in ``s`` with real coefficients."""


@dataclass(frozen=True)
class CharPoly:
    """``P(s, q) = sum_k coeffs[k](q) s**k`` in the parameters ``params`` (ascending).

    ``discrete`` marks a polynomial in ``z`` (roots must lie in the unit disc).
    """

    coeffs: tuple[sp.Expr, ...]
    params: tuple[str, ...]
    name: str = "P"
    discrete: bool = False

    def __post_init__(self):
        if len(self.coeffs) < 2:
            raise NotAPolynomial(f"{self.name}: degree 0 in s, there are no roots to place")
        known = set(self.symbols)
        for k, c in enumerate(self.coeffs):
            extra = {str(x) for x in as_sympy(c).free_symbols} - {str(x) for x in known}
            if extra:
                raise UnknownSymbol(
                    f"{self.name}: coefficient of s^{k} uses {sorted(extra)}, which are not "
                    f"parameters ({', '.join(self.params) or 'none declared'})"
                )

    @property
    def degree(self) -> int:
        return len(self.coeffs) - 1

    @cached_property
    def symbols(self) -> tuple[sp.Symbol, ...]:
        return tuple(sp.Symbol(n) for n in self.params)

    @cached_property
    def exact(self) -> ExactFamily | None:
        """The coefficients as polynomials in the parameters with rational coefficients
        (:class:`~mbd.analysis.exact.ExactFamily`), or ``None`` if they are not."""
        return ExactFamily.of(self.coeffs, self.symbols)

    @cached_property
    def _numeric(self):
        return sp.lambdify(self.symbols, list(self.coeffs), "numpy")

    def expr(self) -> sp.Expr:
        """The polynomial as one SymPy expression in ``s``."""
        return sum(c * S**k for k, c in enumerate(self.coeffs))

    def coefficients(self, q: np.ndarray) -> np.ndarray:
        """Coefficients for parameter rows ``q`` (shape ``(N, m)``): shape ``(N, n + 1)``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.shape[1] != len(self.params):
            raise PolynomialError(
                f"{self.name}: expected {len(self.params)} parameter columns "
                f"({', '.join(self.params)}), got {q.shape[1]}"
            )
        return self.coefficient_columns(q.T).T

    def coefficient_columns(self, q: np.ndarray) -> np.ndarray:
        """Coefficients by power for parameter columns ``q`` (shape ``(m, N)``): shape
        ``(n + 1, N)``, ``[k]`` multiplying ``s**k`` (the layout of the fast verdicts)."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[0] != len(self.params):
            raise PolynomialError(
                f"{self.name}: expected parameter columns of shape ({len(self.params)}, N) "
                f"for ({', '.join(self.params)}), got {q.shape}"
            )
        with np.errstate(all="ignore"):
            vals = self._numeric(*q)
        out = np.empty((self.degree + 1, q.shape[1]))
        for k, v in enumerate(vals):
            out[k] = v
        return out

    def at(self, values: Mapping[str, float]) -> np.ndarray:
        """Coefficients at one parameter point given by name."""
        return self.coefficients(np.array([[float(values[n]) for n in self.params]]))[0]

    def restrict(self, fixed: Mapping[str, float]) -> CharPoly:
        """The polynomial with some parameters fixed (a slice)."""
        subs = {sp.Symbol(k): float(v) for k, v in fixed.items()}
        rest = tuple(n for n in self.params if n not in fixed)
        return CharPoly(
            tuple(as_sympy(c).subs(subs) for c in self.coeffs), rest, self.name, self.discrete
        )

    def dependence(self) -> str:
        """How the coefficients depend on the parameters.

        One of ``"affine"``, ``"multilinear"``, ``"polynomial"`` or ``"nonlinear"``.
        """
        syms = self.symbols
        kinds = {"affine"}
        for c in self.coeffs:
            c = sp.expand(c)
            if not syms or not c.free_symbols:
                continue
            if not c.is_polynomial(*syms):
                return "nonlinear"
            poly = sp.Poly(c, *syms)
            if poly.total_degree() <= 1:
                continue
            kinds.add("multilinear" if max(max(m) for m in poly.monoms()) <= 1 else "polynomial")
        for kind in ("polynomial", "multilinear"):
            if kind in kinds:
                return kind
        return "affine"

    def independent_coefficients(self) -> bool:
        """True if no parameter enters two coefficients (an interval polynomial's box)."""
        seen: set[sp.Symbol] = set()
        for c in self.coeffs:
            syms = as_sympy(c).free_symbols
            if syms & seen:
                return False
            seen |= syms
        return True

    def __str__(self) -> str:
        return str(sp.collect(sp.expand(self.expr()), S))


def _coeffs_of(expr: sp.Expr, params: Sequence[str], where: str) -> tuple[sp.Expr, ...]:
    allowed = {"s", *params}
    undefined = {str(f.func) for f in expr.atoms(sp.core.function.AppliedUndef)}
    if undefined:
        raise UnknownSymbol(f"{where}: unknown function(s) {sorted(undefined)}")
    unknown = sorted(str(x) for x in expr.free_symbols if str(x) not in allowed)
    if unknown:
        raise UnknownSymbol(
            f"{where}: unknown symbol(s) {unknown}; declare them as parameters NAME=LO:HI "
            f"(declared: {', '.join(params) or 'none'}; the variable is s)"
        )
    expr = sp.expand(expr)
    if not expr.is_polynomial(S):
        raise NotAPolynomial(
            f"{where}: {expr} is not a polynomial in s (s must appear only in "
            "non-negative integer powers; for a transfer function use its denominator)"
        )
    coeffs = tuple(sp.Poly(expr, S).all_coeffs()[::-1]) if expr.has(S) else (expr,)
    for k, c in enumerate(coeffs):
        if c.has(sp.I) or c.has(sp.zoo) or c.has(sp.nan) or c.has(sp.oo):
            raise NotAPolynomial(f"{where}: coefficient of s^{k} ({c}) is not real and finite")
    return coeffs


def _parse(text: str, params: Sequence[str], where: str) -> Expression:
    """The user's text through the arithmetic grammar (never Python's): ``s``, the
    parameters, the constants and the one-argument functions of :mod:`mbd.expressions`."""
    for name in params:
        if not is_identifier(name) or name == "s" or name in FUNCTIONS or name in CONSTANTS:
            raise PolynomialError(f"{where}: {name!r} cannot be a parameter name")
    try:
        return parse(text, ("s", *params), functions=FUNCTIONS, constants=CONSTANTS)
    except UnknownName as exc:
        raise UnknownSymbol(
            f"{where}: {exc.summary} (declare parameters as NAME=LO:HI; the variable is s)"
        ) from None
    except ExpressionError as exc:
        raise NotAPolynomial(f"{where}: {exc}") from None


def _to_sympy(parsed: Expression, where: str, evaluate: bool = True) -> sp.Expr:
    try:
        return parsed.to_sympy({"s": S}, evaluate=evaluate)
    except ExpressionError as exc:  # division by an exact zero
        raise NotAPolynomial(f"{where}: {exc}") from None


def _where(kind: str, text: str) -> str:
    """``kind 'text'`` with a long text shortened (the caret line shows the position)."""
    return f"{kind} {text if len(text) <= 60 else text[:57] + '...'!r}"


def from_expression(
    text: str, params: Sequence[str], name: str = "P", discrete: bool = False
) -> CharPoly:
    """Parse a polynomial in ``s`` (``^`` or ``**`` for powers) in the parameters ``params``."""
    where = _where("polynomial", text)
    expr = _to_sympy(_parse(text, params, where), where)
    return CharPoly(_coeffs_of(expr, params, where), tuple(params), name, discrete)


def from_transfer_function(
    tf: Any, params: Sequence[str] = (), name: str = "W", discrete: bool = False
) -> CharPoly:
    """The characteristic polynomial (the denominator) of a transfer function.

    ``tf`` is an expression string in ``s`` and ``params`` (``discrete``: ``s`` stands for
    ``z``; a quotient's common factors are *not* cancelled, so hidden unstable modes stay
    visible; a sum of fractions is brought to a common denominator) or a SISO
    :class:`control.TransferFunction` (no parameters; discrete if it has a ``dt``).
    """
    if isinstance(tf, str):
        where = _where("transfer function", tf)
        parsed = _parse(tf, params, where)
        num, den = (sp.expand(x) for x in sp.fraction(_to_sympy(parsed, where, False)))
        if not (num.is_polynomial(S) and den.is_polynomial(S)):
            # a sum of fractions: bring it to one denominator (identical factors merge)
            _, den = sp.fraction(sp.together(_to_sympy(parsed, where)))
        return CharPoly(_coeffs_of(den, params, where), tuple(params), name, discrete)
    import control

    if not isinstance(tf, control.TransferFunction) or tf.ninputs != 1 or tf.noutputs != 1:
        raise PolynomialError(f"{name}: expected an expression or a SISO TransferFunction")
    den = np.asarray(tf.den[0][0], dtype=float)[::-1]
    return CharPoly(tuple(sp.Float(c) for c in den), (), name, discrete=bool(tf.dt))


def _exact(value: float) -> sp.Rational:
    """A float as the exact rational of its shortest decimal representation."""
    return sp.Rational(repr(float(value)))


def _decided(condition: Any, fn: ca.Function) -> sp.Integer:
    """1 or 0 for a condition that the operating point decides; an error otherwise."""
    if condition in (sp.true, sp.false):
        return sp.Integer(int(bool(condition)))
    raise PolynomialError(
        f"{fn.name()}: the linearised loop switches on an uncertain parameter "
        f"({condition}); choose an operating point where the switch is decided"
    )


def _replay(fn: ca.Function, args: Sequence[Sequence[Any]]) -> list[list[Any]]:
    """Evaluate a CasADi SX function on arbitrary Python numbers (here SymPy objects)."""
    unary = {
        ca.OP_NEG: lambda a: -a,
        ca.OP_SQ: lambda a: a * a,
        ca.OP_TWICE: lambda a: 2 * a,
        ca.OP_SINH: sp.sinh,
        ca.OP_COSH: sp.cosh,
        ca.OP_ATAN: sp.atan,
        ca.OP_SQRT: sp.sqrt,
        ca.OP_EXP: sp.exp,
        ca.OP_LOG: sp.log,
        ca.OP_SIN: sp.sin,
        ca.OP_COS: sp.cos,
        ca.OP_TAN: sp.tan,
        ca.OP_INV: lambda a: 1 / a,
        ca.OP_FABS: sp.Abs,
        ca.OP_TANH: sp.tanh,
        ca.OP_ASSIGN: lambda a: a,
    }
    binary = {
        ca.OP_ADD: lambda a, b: a + b,
        ca.OP_SUB: lambda a, b: a - b,
        ca.OP_MUL: lambda a, b: a * b,
        ca.OP_DIV: lambda a, b: a / b,
        ca.OP_POW: lambda a, b: a**b,
        ca.OP_CONSTPOW: lambda a, b: a**b,
        ca.OP_FMAX: sp.Max,
        ca.OP_FMIN: sp.Min,
        # limits and switches of a controller: decided at the operating point, or an error
        ca.OP_LT: lambda a, b: _decided(sp.Lt(a, b), fn),
        ca.OP_LE: lambda a, b: _decided(sp.Le(a, b), fn),
        ca.OP_EQ: lambda a, b: _decided(sp.Eq(a, b), fn),
        ca.OP_NE: lambda a, b: _decided(sp.Ne(a, b), fn),
        ca.OP_AND: lambda a, b: _decided(sp.And(a != 0, b != 0), fn),
        ca.OP_OR: lambda a, b: _decided(sp.Or(a != 0, b != 0), fn),
        ca.OP_IF_ELSE_ZERO: lambda c, a: a if _decided(sp.Ne(c, 0), fn) else sp.Integer(0),
    }
    unary[ca.OP_NOT] = lambda a: _decided(sp.Eq(a, 0), fn)
    work: dict[int, Any] = {}
    outs = [[sp.Integer(0)] * fn.nnz_out(i) for i in range(fn.n_out())]
    for k in range(fn.n_instructions()):
        op, i, o = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_CONST:
            work[o[0]] = _exact(fn.instruction_constant(k))
        elif op == ca.OP_INPUT:
            work[o[0]] = args[i[0]][i[1]]
        elif op == ca.OP_OUTPUT:
            outs[o[0]][o[1]] = work[i[0]]
        elif op in unary:
            work[o[0]] = unary[op](work[i[0]])
        elif op in binary:
            work[o[0]] = binary[op](work[i[0]], work[i[1]])
        else:
            raise PolynomialError(
                f"CasADi operation {op} in {fn.name()} has no symbolic counterpart here"
            )
    return outs


def from_system(
    system: System,
    uncertain: Sequence[str],
    x0: Sequence[float] | None = None,
    u0: Sequence[float] | None = None,
) -> CharPoly:
    """``det(s I - A(q))`` of a System's closed loop, symbolic in ``uncertain`` parameters.

    The System must carry its closed loop in one partition (continuous, or discrete for a
    polynomial in ``z``); the Jacobian ``A = df/dx`` is taken at ``(x0, u0)`` (default:
    the start values) with the other parameters at their nominal values (as exact
    rationals).  Denominators in the parameters are cleared, so ``a_n(q)`` is their
    common denominator.
    """
    if system.continuous is not None and system.discrete is not None:
        raise PolynomialError(
            f"model '{system.name}' is hybrid (continuous plant and discrete controller); "
            "its Gamma analysis needs the closed loop in one partition: provide a "
            "continuous-time closed-loop model or discretise the plant"
        )
    for n in uncertain:
        system.parameter(n)
    part = system.continuous or system.discrete
    fn = part.f if system.continuous is not None else part.F
    nx = len(part.states)
    if nx == 0:
        raise PolynomialError(f"model '{system.name}' has no states, so no poles")
    xs, ps = ca.SX.sym("x", nx), ca.SX.sym("p", len(system.parameters))
    x = np.asarray(part.x0 if x0 is None else x0, dtype=float)
    u = np.array([s.start for s in part.inputs] if u0 is None else u0, dtype=float)
    A_x = ca.jacobian(fn(xs, u, ps), xs)  # nonlinear loops: A depends on x, fix it at x0
    jac = ca.Function("A", [ps], [ca.densify(ca.substitute(A_x, xs, ca.DM(x)))])
    symbols = [sp.Symbol(n) for n in uncertain]
    pvals: list[Any] = []
    for p in system.parameters:
        pvals.append(
            symbols[list(uncertain).index(p.name)] if p.name in uncertain else _exact(p.value)
        )
    entries = _replay(jac, [pvals])[0]
    A = sp.Matrix(nx, nx, lambda r, c: entries[r + c * nx])  # column-major nonzeros
    lam = sp.Symbol("lambda_")
    poly = sp.Poly(A.charpoly(lam).as_expr(), lam)
    coeffs = [sp.cancel(c) for c in poly.all_coeffs()[::-1]]
    # clear denominators (e.g. 1/m): the roots are unchanged wherever the common
    # denominator is non-zero, and where it vanishes the leading coefficient does too,
    # so the degree-drop check reports it instead of dividing by zero
    common = sp.lcm_list([sp.fraction(c)[1] for c in coeffs])
    coeffs = tuple(sp.expand(sp.cancel(c * common)) for c in coeffs)
    return CharPoly(coeffs, tuple(uncertain), system.name, system.continuous is None)
