"""Errors of code generation: every message names the model, the item and what to do.

A model that cannot become C as asked is a :class:`CodegenError`, a bad value given for
the model (:class:`~mbd.errors.ModelError`); a build that failed on valid generated code
(the compiler, the toolchain, the cache) is a :class:`BuildError`, neither a value nor a
lookup error (see :mod:`mbd.errors`).
"""

from __future__ import annotations

import shlex
from collections.abc import Sequence

from mbd.errors import MbdError
from mbd.system import ModelError

__all__ = [
    "BuildError",
    "CLiteralError",
    "CodegenError",
    "CompileError",
    "NotACIdentifier",
    "NoSuchPartition",
]

#: How many lines of the compiler's output a :class:`CompileError` message shows.
DIAGNOSTIC_LINES = 20


class CodegenError(ModelError):
    """A model that cannot be turned into C as asked."""


class NotACIdentifier(CodegenError):
    """A name that must become a C identifier but cannot (syntax, keyword, reserved, clash)."""


class NoSuchPartition(CodegenError, LookupError):
    """The requested part (e.g. ``controller``) does not exist in the model."""


class CLiteralError(CodegenError):
    """A Python value that has no C literal (a non-finite double, a string with a NUL)."""


class BuildError(MbdError):
    """Generated code could not be built (the toolchain, its environment, its outputs)."""


class CompileError(BuildError):
    """The C compiler failed or is missing.

    Attributes
    ----------
    command:
        The command line that was run (a list of arguments).
    diagnostics:
        The first :data:`DIAGNOSTIC_LINES` lines of the compiler's output, also in the
        message.
    output:
        The compiler's whole output (standard error, else standard output).
    """

    def __init__(self, what: str, command: Sequence[str], output: str) -> None:
        self.what = what
        self.command = list(command)
        self.output = output
        lines = output.strip().splitlines()
        self.diagnostics = lines[:DIAGNOSTIC_LINES]
        more = len(lines) - len(self.diagnostics)
        tail = f"\n... ({more} more lines)" if more > 0 else ""
        super().__init__(
            f"{what} failed: {shlex.join(self.command)}\n" + "\n".join(self.diagnostics) + tail
        )

    def __reduce__(self):  # worker processes send it back whole (SIL sweeps)
        return type(self), (self.what, self.command, self.output)
