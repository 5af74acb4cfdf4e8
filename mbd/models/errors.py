"""The errors of the modeling layer: each names the component path and what to do.

All derive from :class:`ModelingError`, itself a :class:`mbd.system.ModelError`, so the
command line reports them as user errors.
"""

from __future__ import annotations

from mbd.system import ModelError

__all__ = [
    "DeclarationError",
    "IncompatibleConnectors",
    "InitializationError",
    "ModelingError",
    "MultirateError",
    "NonlinearLoop",
    "StructurallySingular",
    "UnbalancedModel",
    "UnconnectedInput",
    "UnitMismatch",
    "UnknownModifier",
]


class ModelingError(ModelError):
    """Base class of the errors raised while building or flattening a component model."""


class DeclarationError(ModelingError):
    """A malformed declaration: duplicate names, bad equations, der() of a non-variable."""


class UnknownModifier(ModelingError, LookupError):
    """A modifier names a parameter or variable the component does not declare."""


class IncompatibleConnectors(ModelingError):
    """``connect(a, b)`` of connectors of different kinds (or two causal outputs)."""


class UnitMismatch(IncompatibleConnectors):
    """``connect(a, b)`` of signals whose units differ."""


class UnconnectedInput(ModelingError):
    """A required causal input of a sub-component is connected to no source."""


class UnbalancedModel(ModelingError):
    """The number of equations differs from the number of unknowns."""


class StructurallySingular(ModelingError):
    """Equations and unknowns cannot be matched, even after index reduction."""


class NonlinearLoop(ModelingError):
    """An algebraic loop that is not linear in its unknowns (no symbolic solution)."""


class InitializationError(ModelingError):
    """Fixed start values that contradict each other or the equations."""


class MultirateError(ModelingError):
    """Sample periods or offsets with no common base period, or conflicting rate groups."""
