"""The one family of errors mbd reports to its user as one line: :class:`MbdError`.

Every exception class of mbd derives from :class:`MbdError`, so ``except MbdError``
catches what mbd raises on purpose and nothing else; :func:`mbd.cli.main` prints one
line for it (``--debug`` shows the traceback).  A class also derives from a built-in
exception that says what kind of mistake it reports, as python-control's
``ControlArgument``/``ControlDimension`` do, so that generic code can catch it without
knowing mbd:

- :class:`ValueError`: an argument, a model, a file's content or a text the user gave is
  wrong (out of range, malformed, inconsistent), as :class:`json.JSONDecodeError` is.
  :class:`ModelError`, the errors about the user's model, are all of this kind.
- :class:`LookupError`: a name given refers to nothing (an unknown model, frame, map,
  symbol, Modelica class, code partition).  Where its family is a :class:`ValueError` it
  is both, as numpy's ``AxisError`` is a ``ValueError`` and an ``IndexError``.
- neither: the input is valid and the work failed for another reason: the operating
  system, a bus, a child process, the C compiler, a scheduler, or a search that found no
  result (a path, a plan).  The underlying :class:`OSError` stays the ``__cause__``.

Interrupts (:class:`mbd.interrupts.Terminated` and the partial results of a Ctrl-C) are
:class:`KeyboardInterrupt`, not errors, and stay outside this family.

Messages name the thing that is wrong in the user's own words (the model, the parameter,
the file, the option's meaning), never a command-line flag: the command line adds the
flag where it knows which one gave the value, by parsing that value inside
:func:`from_option`.

The module lives apart from :mod:`mbd.system` so that the command line can name these
classes before the numerical libraries load: a Ctrl-C during that second of imports is
then an interrupt like any other, not a traceback.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["MbdError", "ModelError", "from_option"]


class MbdError(Exception):
    """Root of every exception mbd raises; the message says what, where and what to do."""

    #: The command-line option that gave the value this error is about, set by
    #: :func:`from_option`; the command line prints it before the message.
    option: str | None = None


class ModelError(MbdError, ValueError):
    """The user's model, or a value given for it, is wrong; the message names the part
    (a component, an equation, a parameter, a signal, the model file)."""


@contextmanager
def from_option(option: str, *kinds: type[MbdError]) -> Iterator[None]:
    """Mark an :class:`MbdError` raised inside (of ``kinds``, default all) as being about
    the value of ``option``.

    The command line parses an option's value inside this block, so the library message
    (which names the thing) reaches the user as ``OPTION: MESSAGE``.

    >>> from mbd.errors import MbdError, from_option
    >>> try:
    ...     with from_option("--fault"):
    ...         raise MbdError("fault 'drop:2': probability 2 is not in [0, 1]")
    ... except MbdError as exc:
    ...     print(f"{exc.option}: {exc}")
    --fault: fault 'drop:2': probability 2 is not in [0, 1]
    """
    caught = kinds or (MbdError,)
    try:
        yield
    except caught as exc:
        exc.option = exc.option or option  # the innermost option is the one that gave it
        raise
