"""C text from Python values: string and double literals, comments, prototypes.

Every generator (controller, FMU, POSIX target, SIL loop) writes values into C through
these functions; :mod:`mbd.codegen.toolchain.templates` registers them as the Jinja
filters ``c_string``, ``c_double``, ``c_comment`` and ``member_comment`` and the global
``c_prototype``.

- Strings (:func:`c_string`) become a quoted literal whose bytes are the UTF-8 encoding of
  the text: printable ASCII as is, ``\\`` and ``"`` escaped, newline, tab and carriage
  return by name, every other byte as a three-digit octal escape (self-terminating, unlike
  ``\\x``).  No two ``?`` ever stand side by side, so no trigraph (``??=`` is ``#`` in
  ISO C, C99 §5.2.1.1, and gcc's ``-std=c99`` applies them) can form.
- Doubles (:func:`c_double`) are written as Python's ``repr``: the shortest decimal that
  reads back as the same double (Steele and White, "How to print floating-point numbers
  accurately", PLDI 1990; the round-trip guarantee of ``%.17g``), which a correctly
  rounding compiler (C99 §6.4.4.2, recommended practice) turns into the same bits.
  Infinities and NaN have no literal and are refused: a template that means ``NAN`` says
  so.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

from mbd.codegen.errors import CLiteralError

__all__ = ["c_comment", "c_double", "c_member_comment", "c_prototype", "c_string"]

_NAMED_ESCAPES = {
    ord("\\"): "\\\\",
    ord('"'): '\\"',
    ord("\n"): "\\n",
    ord("\t"): "\\t",
    ord("\r"): "\\r",
}

# One line holds a prototype up to this width; longer ones take a parameter per line.
_PROTOTYPE_WIDTH = 96


def c_string(text: str) -> str:
    """``text`` as a C string literal, quotes included.

    >>> print(c_string('say "??=" \\\\ µ'))
    "say \\"?\\?=\\" \\\\ \\302\\265"
    """
    if not isinstance(text, str):
        raise CLiteralError(f"a C string literal needs text, got {text!r}")
    try:
        data = text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise CLiteralError(f"{text!r} is not valid Unicode text ({exc.reason})") from None
    if 0 in data:
        raise CLiteralError(f"{text!r} contains a NUL character, which would end the C string")
    out = []
    last = ""
    for byte in data:
        if byte in _NAMED_ESCAPES:
            piece = _NAMED_ESCAPES[byte]
        elif byte == ord("?") and last == "?":
            piece = "\\?"
        elif 0x20 <= byte < 0x7F:
            piece = chr(byte)
        else:
            piece = f"\\{byte:03o}"
        out.append(piece)
        last = piece[-1]
    return '"' + "".join(out) + '"'


def c_double(value: float) -> str:
    """``value`` as a C double constant that reads back bit for bit.

    >>> c_double(0.1), c_double(-0.0), c_double(1e-300), c_double(3)
    ('0.1', '-0.0', '1e-300', '3.0')
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise CLiteralError(f"a C double constant needs a real number, got {value!r}")
    try:
        x = float(value)
    except OverflowError:
        raise CLiteralError(f"{value!r} is beyond the range of a double") from None
    if not math.isfinite(x):
        raise CLiteralError(
            f"{x!r} has no C literal; a template writes INFINITY or NAN (math.h) explicitly"
        )
    return repr(x)


def c_comment(text: Any) -> str:
    """``text`` made safe inside a ``/* ... */`` comment: control characters become
    spaces, ``*/`` and ``/*`` are broken up, and so is ``??`` (trigraphs act in comments
    too: ``??/`` before a newline continues the line)."""
    text = "".join(ch if ch >= " " else " " for ch in str(text))
    return text.replace("*/", "* /").replace("/*", "/ *").replace("??", "? ?")


def c_member_comment(item: Mapping[str, Any], with_value: bool = False) -> str:
    """The comment after a struct member of a signal or parameter entry of a template
    context: ``[unit] description; range [min, max]`` (and ``nominal value``), or ``""``."""
    head = " ".join(
        t for t in (f"[{item['unit']}]" if item.get("unit") else "", item.get("description")) if t
    )
    parts = [head] if head else []
    if item.get("min") is not None or item.get("max") is not None:
        lo = "-inf" if item.get("min") is None else f"{item['min']:g}"
        hi = "inf" if item.get("max") is None else f"{item['max']:g}"
        parts.append(f"range [{lo}, {hi}]")
    if with_value:
        parts.append(f"nominal {item['value']!r}")
    return f" /* {c_comment('; '.join(parts))} */" if parts else ""


def c_prototype(head: str, args: Sequence[str], end: str = ";") -> str:
    """A function prototype (``end=";"``) or the head of its definition (``end=""``):
    ``head(args)`` on one line when it fits, else one parameter per line.

    >>> c_prototype("void pid_init", ["pid_t *m"])
    'void pid_init(pid_t *m);'
    """
    one = f"{head}({', '.join(args)}){end}"
    if len(one) <= _PROTOTYPE_WIDTH:
        return one
    return f"{head}(\n    " + ",\n    ".join(args) + f"){end}"
