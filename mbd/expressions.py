"""Arithmetic expressions from users, read by a grammar that cannot run code.

Polynomials and transfer functions (``mbd gamma``), ``--set`` and ``--tune`` values,
numbers in SIL scenario files and ARPS expressions are text that other people write.
SymPy's ``sympify``/``parse_expr`` evaluate such text as Python (``__import__('os')``
runs), so all of it goes through this module instead: a hand-written tokenizer and
recursive-descent parser of arithmetic, whose tree is turned into SymPy expressions or
floats node by node.  No text ever reaches ``eval``, ``exec``, ``compile`` or ``sympify``.

Grammar (the caller says which names, constants and functions a context allows)::

    expression := sum
    sum        := product (("+" | "-") product)*
    product    := unary (("*" | "/") unary)*
    unary      := ("+" | "-") unary | power
    power      := primary (("^" | "**") unary)?         right-associative
    primary    := NUMBER | NAME | CONSTANT | FUNCTION "(" sum ")" | "(" sum ")"
    NUMBER     := ASCII digits, optional fraction and exponent: 2, 0.5, .5, 1e-3

Precedence and associativity are Python's (``-2^2 == -4``, ``2^3^2 == 512``,
``2^-1 == 0.5``); exponents are integer constants.  Before anything is built, the length
of the text, its nesting depth and the size of what it denotes are checked against
:class:`Limits`: the degree, the number of monomials of the expanded form (bounded by
products of term counts and by ``C(degree + n, n)`` for ``n`` atoms) and the bits of
exact constants, so ``(s + q1 + q2 + q3)^64`` is refused before SymPy expands it.

Errors are :class:`ExpressionError`: one line that says what is wrong, at which column,
and what the context allows (:attr:`ExpressionError.summary`), then the text with a caret
under the position (:attr:`ExpressionError.caret`).

Example
-------
>>> e = parse("2*q^2 - q/4", names=["q"])
>>> e.evaluate({"q": 2.0}), e.to_sympy()
(7.5, 2*q**2 - q/4)
"""

from __future__ import annotations

import keyword
import math
import numbers
import re
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from mbd.system import ModelError

__all__ = [
    "CONSTANTS",
    "FUNCTIONS",
    "Expression",
    "ExpressionError",
    "Limits",
    "UnknownName",
    "as_sympy",
    "is_identifier",
    "parse",
    "parse_number",
]


@dataclass(frozen=True)
class Limits:
    """Bounds checked while parsing, before anything is evaluated or allocated."""

    #: characters of text
    max_length: int = 4096
    #: nested parentheses, signs, function calls and exponents
    max_depth: int = 64
    #: ``|n|`` of a power ``x^n``
    max_exponent: int = 64
    #: total degree in the names and function calls (dense coefficient arrays)
    max_degree: int = 256
    #: monomials of the fully expanded form
    max_terms: int = 10_000
    #: ``log2`` of the magnitude of exact (integer and rational) constants
    max_bits: int = 16_384


@dataclass(frozen=True)
class _Function:
    sympy_name: str
    numeric: Callable[[float], float]


# the one place that maps a user's function name to code: fixed names, fixed targets
_FUNCTIONS: dict[str, _Function] = {
    "sqrt": _Function("sqrt", math.sqrt),
    "exp": _Function("exp", math.exp),
    "log": _Function("log", math.log),
    "sin": _Function("sin", math.sin),
    "cos": _Function("cos", math.cos),
    "tan": _Function("tan", math.tan),
    "asin": _Function("asin", math.asin),
    "acos": _Function("acos", math.acos),
    "atan": _Function("atan", math.atan),
    "sinh": _Function("sinh", math.sinh),
    "cosh": _Function("cosh", math.cosh),
    "tanh": _Function("tanh", math.tanh),
    "abs": _Function("Abs", abs),
}
_CONSTANTS: dict[str, tuple[str, float]] = {"pi": ("pi", math.pi), "e": ("E", math.e)}

#: Names of the functions a context may allow (each takes one argument).
FUNCTIONS: tuple[str, ...] = tuple(_FUNCTIONS)
#: Names of the constants a context may allow.
CONSTANTS: tuple[str, ...] = tuple(_CONSTANTS)

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NUMBER = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE]([+-]?[0-9]+))?")
_OPERATORS = ("**", "+", "-", "*", "/", "^", "(", ")")
_WHITESPACE = " \t\r\n"
_MAX_LITERAL = 100  # characters of one number
_MAX_DECIMAL_EXPONENT = 400  # beyond, a literal is outside the range of a double anyway
_REFUSED = {
    "'": "strings are not allowed",
    '"': "strings are not allowed",
    "[": "subscripts and lists are not allowed",
    "]": "subscripts and lists are not allowed",
    "{": "braces are not allowed",
    "}": "braces are not allowed",
    ".": "attribute access ('.') is not allowed",
    ",": "',' is not allowed (functions take one argument; no tuples)",
    "=": "assignments and comparisons are not allowed",
    "<": "comparisons are not allowed",
    ">": "comparisons are not allowed",
    "!": "comparisons and '!' are not allowed",
    ":": "':' is not allowed (no slices, lambdas or annotations)",
    ";": "';' is not allowed (one expression only)",
}


class ExpressionError(ModelError):
    """Text that is not an allowed expression, or an expression that cannot be evaluated.

    ``str()`` is one line (``summary``): what, at which column (1-based), what is allowed;
    ``caret`` shows the text with a ``^`` under the position, for callers that can show
    more than one line (``mbd --debug``).
    """

    def __init__(self, reason: str, text: str, position: int, allowed: str = "") -> None:
        self.reason, self.text, self.position, self.allowed = reason, text, position, allowed
        self.summary = f"{reason} at column {position + 1}" + (f"; {allowed}" if allowed else "")
        self.caret = _caret(text, position)
        super().__init__(self.summary)

    def __reduce__(self):
        return type(self), (self.reason, self.text, self.position, self.allowed)


class UnknownName(ExpressionError, LookupError):
    """A name or function that the context does not declare."""


def _shown(ch: str) -> str:
    """One character as it is printed: printable ASCII itself, anything else escaped."""
    if ch in _WHITESPACE:
        return " "
    return ch if " " <= ch <= "~" else ascii(ch)[1:-1]


def _caret(text: str, position: int, width: int = 76) -> str:
    """Two indented lines: the text (escaped, cut to ``width`` around the position) and
    a ``^`` under ``position``."""
    start = max(0, position - width)  # only the neighbourhood: the text may be huge
    lead = "..." if start else ""
    pieces = [_shown(c) for c in text[start : position + width]]
    shown = lead + "".join(pieces) + ("..." if position + width < len(text) else "")
    col = len(lead) + sum(len(p) for p in pieces[: position - start])
    if len(shown) > width:
        lo = min(max(0, col - width // 2), len(shown) - width)
        cut = shown[lo : lo + width]
        if lo > 0:
            cut = "..." + cut[3:]
        if lo + width < len(shown):
            cut = cut[:-3] + "..."
        shown, col = cut, col - lo
    return f"    {shown}\n    {' ' * col}^"


@dataclass(frozen=True)
class _Size:
    """Upper bounds of what a subtree denotes once expanded."""

    terms: int  # monomials
    degree: int  # total degree in the atoms
    atoms: frozenset[str]  # names and (each) function call of non-constant argument
    bits: int  # log2 of the magnitude of its exact constants (the L1 norm of coefficients)


@dataclass(frozen=True)
class _Number:
    pos: int
    text: str
    value: Fraction
    size: _Size


@dataclass(frozen=True)
class _Name:
    pos: int
    name: str
    size: _Size


@dataclass(frozen=True)
class _Constant:
    pos: int
    name: str
    size: _Size


@dataclass(frozen=True)
class _Call:
    pos: int
    name: str
    argument: _Node
    size: _Size


@dataclass(frozen=True)
class _Negation:
    pos: int
    operand: _Node
    size: _Size


@dataclass(frozen=True)
class _Sum:
    """``terms``: (sign +1/-1, position of the sign, operand); the first sign is +1."""

    pos: int
    terms: tuple[tuple[int, int, _Node], ...]
    size: _Size


@dataclass(frozen=True)
class _Product:
    """``factors``: (divide?, position of the operator, operand); the first multiplies."""

    pos: int
    factors: tuple[tuple[bool, int, _Node], ...]
    size: _Size


@dataclass(frozen=True)
class _Power:
    pos: int  # the operator
    base: _Node
    exponent: int
    size: _Size


_Node = _Number | _Name | _Constant | _Call | _Negation | _Sum | _Product | _Power


@dataclass(frozen=True)
class Expression:
    """A parsed expression: the text, its tree and the declared names it uses."""

    text: str
    names: frozenset[str]
    _root: _Node

    def to_sympy(self, symbols: Mapping[str, Any] | None = None, *, evaluate: bool = True):
        """The expression in SymPy, built node by node from the tree.

        ``symbols`` gives the object for a name (default ``sympy.Symbol(name)``).
        ``evaluate=False`` keeps SymPy from combining terms (a quotient stays a quotient
        with its common factors).  Division by an exact zero is an :class:`ExpressionError`.
        """
        import sympy as sp

        symbols = symbols or {}
        env = {n: symbols[n] if n in symbols else sp.Symbol(n) for n in self.names}
        return _SympyBuilder(self.text, env, evaluate).build(self._root)

    def evaluate(self, values: Mapping[str, float] | None = None) -> float:
        """The value in floating point, folded left to right as Python does.

        Division by zero, overflow to ``inf`` and arguments outside a function's domain are
        :class:`ExpressionError` at the operation's column.
        """
        values = values or {}
        missing = sorted(self.names - set(values))
        if missing:
            raise ExpressionError(f"no value given for {missing[0]!r}", self.text, 0)
        return _evaluate(self._root, values, self.text)


def parse(
    text: str,
    names: Collection[str] = (),
    *,
    functions: Collection[str] = (),
    constants: Collection[str] = (),
    powers: bool = True,
    limits: Limits = Limits(),
) -> Expression:
    """Parse ``text`` as arithmetic on the declared ``names``.

    Parameters
    ----------
    text
        What the user wrote.
    names
        Declared names (identifiers, not Python keywords, distinct from the allowed
        functions and constants).
    functions, constants
        Which of :data:`FUNCTIONS` and :data:`CONSTANTS` this context allows.
    powers
        Whether ``^`` and ``**`` are allowed.
    limits
        Length, depth and size bounds.

    Raises
    ------
    ExpressionError
        Anything outside the grammar (``UnknownName`` for undeclared names and
        functions), with the column and what is allowed.
    """
    if not isinstance(text, str):
        raise TypeError(f"an expression is text, got {type(text).__name__}")
    if isinstance(names, str):
        raise TypeError(f"names is a collection of names, got the string {names!r}")
    _check_declarations(names, functions, constants)
    parser = _Parser(text, frozenset(names), frozenset(functions), frozenset(constants), powers)
    return parser.run(limits)


def parse_number(text: str, *, limits: Limits = Limits()) -> float:
    """A constant expression (numbers, ``pi``, ``e``, the :data:`FUNCTIONS`) as a finite
    float; e.g. ``"2*pi/3"``, ``"1e-3"``, ``"sqrt(2)/2"``."""
    return parse(text, functions=FUNCTIONS, constants=CONSTANTS, limits=limits).evaluate()


def as_sympy(value: Any):
    """A number or SymPy object as SymPy, never by reading text (unlike ``sympify``).

    Integers and fractions stay exact, other reals become ``Float`` (finite only).
    """
    import sympy as sp

    if isinstance(value, sp.Basic):
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(
            f"expected a number or a SymPy expression, got {type(value).__name__} "
            f"{str(value)[:40]!r} (text goes through mbd.expressions.parse)"
        )
    if isinstance(value, numbers.Integral):
        return sp.Integer(int(value))
    if isinstance(value, numbers.Rational):
        return sp.Rational(int(value.numerator), int(value.denominator))
    v = float(value)
    if not math.isfinite(v):
        raise ModelError(f"expected a finite number, got {v}")
    return sp.Float(v)


def is_identifier(name: str) -> bool:
    """Whether ``name`` can be declared: ASCII letters, digits and ``_``, not a keyword."""
    return (
        isinstance(name, str) and bool(_IDENTIFIER.fullmatch(name)) and not keyword.iskeyword(name)
    )


def _check_declarations(
    names: Collection[str], functions: Collection[str], constants: Collection[str]
) -> None:
    # The declarations come from mbd's code, not from the text: a wrong one is the
    # programmer's ValueError (the user's names are checked below, as ExpressionErrors).
    for f in functions:
        if f not in _FUNCTIONS:
            raise ValueError(f"{f!r} is not one of the functions {', '.join(FUNCTIONS)}")
    for c in constants:
        if c not in _CONSTANTS:
            raise ValueError(f"{c!r} is not one of the constants {', '.join(CONSTANTS)}")
    for n in names:
        if not is_identifier(n):
            raise ExpressionError(
                f"{str(n)[:40]!r} cannot be a name (letters, digits and '_', not a Python keyword)",
                str(n),
                0,
            )
        if n in functions or n in constants:
            raise ExpressionError(
                f"{n!r} cannot be a name here: it is a function or constant", n, 0
            )


def _listing(items: Collection[str], limit: int = 12) -> str:
    items = sorted(items)
    head = ", ".join(items[:limit])
    return head + (f", ... ({len(items)} in all)" if len(items) > limit else "")


@dataclass(frozen=True)
class _Token:
    kind: str  # "number", "name", "op", "end"
    text: str
    pos: int


class _Parser:
    def __init__(self, text, names, functions, constants, powers) -> None:
        self.text, self.names, self.functions = text, names, functions
        self.constants, self.powers = constants, powers
        self.i, self.depth, self.used = 0, 0, set()

    # --- messages -----------------------------------------------------------------
    def _grammar(self) -> str:
        parts = ["numbers"]
        if self.names:
            parts.append(f"names {_listing(self.names)}")
        if self.constants:
            parts.append(f"constants {_listing(self.constants)}")
        if self.functions:
            parts.append(f"functions {_listing(self.functions, 6)}")
        parts.append("+ - * / ^ **" if self.powers else "+ - * /")
        return "allowed: " + "; ".join(parts) + "; parentheses"

    def _names_allowed(self) -> str:
        known = self.names | self.constants
        if not known:
            return "no names are allowed here, only numbers" + (
                f" and the functions {_listing(self.functions)}" if self.functions else ""
            )
        return f"names allowed here: {_listing(known)}"

    def _functions_allowed(self) -> str:
        if not self.functions:
            return "no functions are allowed here"
        return f"functions allowed here: {_listing(self.functions)}"

    def error(self, reason: str, pos: int, allowed: str | None = None) -> ExpressionError:
        return ExpressionError(
            reason, self.text, pos, self._grammar() if allowed is None else allowed
        )

    # --- tokens -------------------------------------------------------------------
    def _token(self) -> _Token:
        text, i = self.text, self.i
        while i < len(text) and text[i] in _WHITESPACE:
            i += 1
        if i == len(text):
            self.i = i
            return _Token("end", "", i)
        ch = text[i]
        m = _NUMBER.match(text, i)
        if m:
            if m.end() - i > _MAX_LITERAL:
                raise self.error(f"number longer than {_MAX_LITERAL} characters", i)
            if m.group(1) is not None and abs(int(m.group(1))) > _MAX_DECIMAL_EXPONENT:
                raise self.error(f"number {m.group()[:30]} is outside the range of a double", i)
            self.i = m.end()
            return _Token("number", m.group(), i)
        m = _IDENTIFIER.match(text, i)
        if m:
            self.i = m.end()
            return _Token("name", m.group(), i)
        for op in _OPERATORS:
            if text.startswith(op, i):
                self.i = i + len(op)
                return _Token("op", op, i)
        if ch in _REFUSED:
            raise self.error(_REFUSED[ch], i)
        if " " <= ch <= "~":
            raise self.error(f"{ch!r} is not an operator of arithmetic", i)
        raise self.error(f"character {ascii(ch)} is not allowed", i)

    def advance(self) -> None:
        self.tok = self._token()

    def unexpected(self, closing: str) -> ExpressionError:
        """An error for the current token where an operator or ``closing`` belongs."""
        t = self.tok
        if t.kind == "end":
            return self.error(f"')' missing (for the {closing})", t.pos)
        if t.text == ")" and not closing:
            return self.error("unmatched ')'", t.pos)
        if t.kind in ("name", "number") or t.text == "(":
            return self.error(
                f"missing operator before {t.text!r} (write '*' for a product)", t.pos
            )
        return self.error(f"expected ')' but found {t.text!r}", t.pos)

    def expect_operand(self) -> ExpressionError:
        t = self.tok
        if t.kind == "end":
            if not self.text.strip():
                return self.error("empty expression", t.pos)
            return self.error("the expression ends where a number, a name or '(' belongs", t.pos)
        return self.error(f"expected a number, a name or '(' but found {t.text!r}", t.pos)

    # --- grammar ------------------------------------------------------------------
    def run(self, limits: Limits) -> Expression:
        self.limits = limits
        if len(self.text) > limits.max_length:
            raise self.error(
                f"expression longer than {limits.max_length} characters ({len(self.text)})",
                limits.max_length,
                "split it, or write the polynomial's coefficients out",
            )
        self.advance()
        root = self.sum()
        if self.tok.kind != "end":
            raise self.unexpected("")
        return Expression(self.text, frozenset(self.used), root)

    def enter(self, pos: int) -> None:
        self.depth += 1
        if self.depth > self.limits.max_depth:
            raise self.error(f"nested deeper than {self.limits.max_depth} levels", pos)

    def sum(self) -> _Node:
        pos = self.tok.pos
        terms = [(1, pos, self.product())]
        while self.tok.kind == "op" and self.tok.text in "+-":
            sign, at = (1 if self.tok.text == "+" else -1), self.tok.pos
            self.advance()
            terms.append((sign, at, self.product()))
        if len(terms) == 1:
            return terms[0][2]
        sizes = [t[2].size for t in terms]
        size = _Size(
            sum(s.terms for s in sizes),
            max(s.degree for s in sizes),
            frozenset().union(*(s.atoms for s in sizes)),
            max(s.bits for s in sizes) + math.ceil(math.log2(len(sizes))),
        )
        return _Sum(pos, tuple(terms), self.checked(size, pos))

    def product(self) -> _Node:
        pos = self.tok.pos
        factors = [(False, pos, self.unary())]
        while self.tok.kind == "op" and self.tok.text in ("*", "/"):
            divide, at = self.tok.text == "/", self.tok.pos
            self.advance()
            factors.append((divide, at, self.unary()))
        if len(factors) == 1:
            return factors[0][2]
        cap = self.limits.max_terms + 1
        terms = 1
        for f in factors:
            terms = min(terms * f[2].size.terms, cap)
        sizes = [f[2].size for f in factors]
        size = _Size(
            terms,
            sum(s.degree for s in sizes),
            frozenset().union(*(s.atoms for s in sizes)),
            sum(s.bits for s in sizes),
        )
        return _Product(pos, tuple(factors), self.checked(size, pos))

    def unary(self) -> _Node:
        t = self.tok
        if t.kind == "op" and t.text in "+-":
            self.enter(t.pos)
            self.advance()
            operand = self.unary()
            self.depth -= 1
            return operand if t.text == "+" else _Negation(t.pos, operand, operand.size)
        return self.power()

    def power(self) -> _Node:
        base = self.primary()
        t = self.tok
        if not (t.kind == "op" and t.text in ("^", "**")):
            return base
        if not self.powers:
            raise self.error("powers are not allowed here", t.pos)
        self.enter(t.pos)
        self.advance()
        exponent_node = self.unary()
        self.depth -= 1
        n = self.integer_exponent(exponent_node, t.pos)
        b = base.size
        k = abs(n)
        size = _Size(
            _binomial_at_most(k + b.terms - 1, k, self.limits.max_terms + 1),
            k * b.degree,
            b.atoms,
            k * b.bits,
        )
        return _Power(t.pos, base, n, self.checked(size, t.pos))

    def primary(self) -> _Node:
        t = self.tok
        if t.kind == "number":
            node = self.number(t)
            self.advance()
            return node
        if t.kind == "name":
            return self.name(t)
        if t.kind == "op" and t.text == "(":
            self.enter(t.pos)
            self.advance()
            inner = self.sum()
            if not (self.tok.kind == "op" and self.tok.text == ")"):
                raise self.unexpected(f"'(' at column {t.pos + 1}")
            self.depth -= 1
            self.advance()
            return inner
        raise self.expect_operand()

    def number(self, t: _Token) -> _Number:
        value, double = Fraction(t.text), float(t.text)  # float(): inf, not an exception
        if not math.isfinite(double) or (double == 0 and value != 0):
            raise self.error(f"number {t.text[:30]} is outside the range of a double", t.pos)
        bits = max(abs(value.numerator).bit_length(), value.denominator.bit_length())
        return _Number(t.pos, t.text, value, self.checked(_Size(1, 0, frozenset(), bits), t.pos))

    def name(self, t: _Token) -> _Node:
        """A name, constant or call; checked before the next token is read, so an unknown
        name is reported before whatever follows it (``os`` of ``os.system``)."""
        rest = self.text[self.i :].lstrip(_WHITESPACE)
        name, called = t.text, rest.startswith("(")
        if keyword.iskeyword(name):
            raise self.error(f"{name!r} is a Python keyword, not arithmetic", t.pos)
        if called:
            if name not in self.functions:
                if name in self.names or name in self.constants:
                    raise self.error(
                        f"{name!r} is not a function", t.pos, self._functions_allowed()
                    )
                raise UnknownName(
                    f"unknown function {name!r}", self.text, t.pos, self._functions_allowed()
                )
            self.advance()
            return self.call(t)
        if name in self.functions:
            raise self.error(f"function {name!r} needs its argument in parentheses", t.pos)
        if name not in self.names and name not in self.constants:
            raise UnknownName(f"unknown name {name!r}", self.text, t.pos, self._names_allowed())
        self.advance()
        if name in self.constants:
            return _Constant(t.pos, name, _Size(1, 0, frozenset(), 2))
        self.used.add(name)
        return _Name(t.pos, name, _Size(1, 1, frozenset([name]), 0))

    def call(self, t: _Token) -> _Call:
        self.enter(self.tok.pos)
        self.advance()  # the "("
        argument = self.sum()
        if not (self.tok.kind == "op" and self.tok.text == ")"):
            raise self.unexpected(f"'{t.text}(' at column {t.pos + 1}")
        self.depth -= 1
        self.advance()
        a = argument.size
        if a.atoms:  # an opaque atom of the polynomial structure
            size = _Size(1, 1, frozenset([f"{t.text}@{t.pos}"]), 0)
        else:
            size = _Size(1, 0, frozenset(), 0)
        return _Call(t.pos, t.text, argument, size)

    def integer_exponent(self, node: _Node, pos: int) -> int:
        value = _exact(node, self)
        if value.denominator != 1:
            raise self.error(
                f"the exponent {value} is not an integer", pos, "powers take integer exponents"
            )
        n = int(value)
        if abs(n) > self.limits.max_exponent:
            raise self.error(
                f"the exponent {n} is larger than {self.limits.max_exponent}",
                pos,
                f"powers take integer exponents of at most {self.limits.max_exponent}",
            )
        return n

    def checked(self, size: _Size, pos: int) -> _Size:
        """``size`` with its term bound tightened by the monomial count, within the limits."""
        lim = self.limits
        if size.degree > lim.max_degree:
            raise self.error(
                f"degree {size.degree} is above {lim.max_degree}",
                pos,
                f"the limit is degree {lim.max_degree}",
            )
        monomials = _binomial_at_most(size.degree + len(size.atoms), size.degree, lim.max_terms + 1)
        terms = min(size.terms, monomials)
        if terms > lim.max_terms:
            raise self.error(
                f"this expands to more than {lim.max_terms} terms",
                pos,
                "factor it differently or use fewer parameters",
            )
        if size.bits > lim.max_bits:
            raise self.error(
                f"a constant larger than 2^{lim.max_bits}",
                pos,
                "numbers must stay within a few thousand digits",
            )
        return _Size(terms, size.degree, size.atoms, size.bits)


def _binomial_at_most(n: int, k: int, cap: int) -> int:
    """``min(C(n, k), cap)`` in at most ``min(k, n - k)`` steps."""
    if k < 0 or n < k:
        return 1
    k = min(k, n - k)
    c = 1
    for i in range(1, k + 1):
        c = c * (n - k + i) // i  # C(n - k + i, i), increasing in i
        if c >= cap:
            return cap
    return c


def _exact(node: _Node, parser: _Parser) -> Fraction:
    """The exact value of a constant subtree (an exponent); names, constants and calls are
    not integer constants."""
    if isinstance(node, _Number):
        return node.value
    if isinstance(node, _Negation):
        return -_exact(node.operand, parser)
    if isinstance(node, _Sum):
        return sum((sign * _exact(n, parser) for sign, _, n in node.terms), Fraction(0))
    if isinstance(node, _Product):
        value = Fraction(1)
        for divide, pos, n in node.factors:
            v = _exact(n, parser)
            if divide and v == 0:
                raise parser.error("division by zero", pos)
            value = value / v if divide else value * v
        return value
    if isinstance(node, _Power):
        base = _exact(node.base, parser)
        if base == 0 and node.exponent < 0:
            raise parser.error("division by zero (0 to a negative power)", node.pos)
        return base**node.exponent
    name = node.name
    raise parser.error(
        f"the exponent must be an integer constant, not {name!r}",
        node.pos,
        "powers take integer exponents",
    )


class _SympyBuilder:
    def __init__(self, text: str, env: Mapping[str, Any], evaluate: bool) -> None:
        import sympy as sp

        self.sp, self.text, self.env, self.ev = sp, text, env, evaluate

    def zero_division(self, pos: int) -> ExpressionError:
        return ExpressionError("division by zero", self.text, pos)

    def negated(self, x):
        if self.ev or x.is_Number:  # a negative number, not -1*number
            return -x
        return self.sp.Mul(self.sp.Integer(-1), x, evaluate=False)

    def build(self, node: _Node):
        sp, ev = self.sp, self.ev
        if isinstance(node, _Number):
            if node.text.isdigit():
                return sp.Integer(int(node.text))
            return sp.Float(node.text)
        if isinstance(node, _Name):
            return self.env[node.name]
        if isinstance(node, _Constant):
            return getattr(sp, _CONSTANTS[node.name][0])
        if isinstance(node, _Call):
            fn = getattr(sp, _FUNCTIONS[node.name].sympy_name)
            return fn(self.build(node.argument), evaluate=ev)
        if isinstance(node, _Negation):
            return self.negated(self.build(node.operand))
        if isinstance(node, _Sum):
            terms = [self.build(n) for _, _, n in node.terms]
            signed = [t if s > 0 else self.negated(t) for (s, _, _), t in zip(node.terms, terms)]
            return sp.Add(*signed, evaluate=ev)
        if isinstance(node, _Product):
            factors = []
            for divide, pos, n in node.factors:
                f = self.build(n)
                if divide:
                    if f == 0:
                        raise self.zero_division(pos)
                    f = sp.Pow(f, sp.Integer(-1), evaluate=ev)
                factors.append(f)
            return sp.Mul(*factors, evaluate=ev)
        base = self.build(node.base)
        if node.exponent < 0 and base == 0:
            raise self.zero_division(node.pos)
        return sp.Pow(base, sp.Integer(node.exponent), evaluate=ev)


def _evaluate(node: _Node, values: Mapping[str, float], text: str) -> float:
    def fail(reason: str, pos: int) -> ExpressionError:
        return ExpressionError(reason, text, pos)

    def finite(v: float, pos: int) -> float:
        if not math.isfinite(v):
            raise fail(f"the result is not finite ({v})", pos)
        return v

    if isinstance(node, _Number):
        return float(node.value)
    if isinstance(node, _Name):
        return finite(float(values[node.name]), node.pos)
    if isinstance(node, _Constant):
        return _CONSTANTS[node.name][1]
    if isinstance(node, _Call):
        x = _evaluate(node.argument, values, text)
        try:
            return finite(_FUNCTIONS[node.name].numeric(x), node.pos)
        except OverflowError:
            raise fail(f"{node.name}({x:g}) overflows", node.pos) from None
        except ValueError:
            raise fail(f"{node.name}({x:g}) is outside the function's domain", node.pos) from None
    if isinstance(node, _Negation):
        return -_evaluate(node.operand, values, text)
    if isinstance(node, _Sum):
        acc = 0.0
        for k, (sign, pos, n) in enumerate(node.terms):
            v = _evaluate(n, values, text)
            acc = v if k == 0 else finite(acc + v if sign > 0 else acc - v, pos)
        return acc
    if isinstance(node, _Product):
        acc = 1.0
        for k, (divide, pos, n) in enumerate(node.factors):
            v = _evaluate(n, values, text)
            if k == 0:
                acc = v
            elif divide:
                if v == 0:
                    raise fail("division by zero", pos)
                acc = finite(acc / v, pos)
            else:
                acc = finite(acc * v, pos)
        return acc
    base = _evaluate(node.base, values, text)
    try:
        return finite(base**node.exponent, node.pos)
    except ZeroDivisionError:
        raise fail("division by zero (0 to a negative power)", node.pos) from None
    except OverflowError:
        raise fail(f"{base:g}^{node.exponent} overflows", node.pos) from None
