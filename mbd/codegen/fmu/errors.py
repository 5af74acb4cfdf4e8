"""Exceptions of the FMU exporter, all :class:`FmuError`, an :class:`~mbd.errors.MbdError`.

A model or option the exporter does not support is a :class:`ValueError`; an FMU that fails
its validation is neither a value nor a lookup error (see :mod:`mbd.errors`).

A compiler failure is the toolchain's :class:`~mbd.codegen.errors.CompileError`, as in
every stage.
"""

from __future__ import annotations

from mbd.errors import MbdError

__all__ = ["FmuError", "FmuValidationError", "UnsupportedFeature"]


class FmuError(MbdError):
    """Base class of every FMU export error."""


class UnsupportedFeature(FmuError, ValueError):
    """The model needs something the FMU runtime cannot do; the message names the feature."""


class FmuValidationError(FmuError):
    """The FMU failed fmpy's validation or mbd's own self-checks."""

    def __init__(self, fmu: str, problems: list[str]) -> None:
        self.problems = list(problems)
        lines = "\n  - ".join(self.problems)
        super().__init__(f"FMU '{fmu}' has {len(self.problems)} problem(s):\n  - {lines}")
