"""The errors of the Modelica front end: each names the class, the file and the line.

All derive from :class:`ModelicaError`, a :class:`~mbd.models.errors.ModelingError`, so
the command line reports them as one line about the user's model.
"""

from __future__ import annotations

from mbd.models.errors import ModelingError

__all__ = [
    "ClassNotFound",
    "DaeFormatError",
    "ModelicaError",
    "ModelicaSourceError",
    "UnsupportedConstruct",
]


class ModelicaError(ModelingError):
    """Base class of the errors raised while reading a Modelica class."""


class ClassNotFound(ModelicaError, LookupError):
    """A class name that is on no Modelica path entry, or a ``.mo`` file that is missing."""


class ModelicaSourceError(ModelicaError):
    """Modelica source that rumoca refuses (syntax, unknown names, unbalanced model)."""


class UnsupportedConstruct(ModelicaError):
    """A construct that mbd does not translate yet (events, external C, tables from files)."""


class DaeFormatError(ModelicaError):
    """rumoca's DAE JSON is not the schema this front end reads."""
