"""The base class of the errors mbd reports to its user as one line.

It lives apart from :mod:`mbd.system` so that the command line can name it before the
numerical libraries load: a Ctrl-C during that second of imports is then an interrupt
like any other, not a traceback.
"""

from __future__ import annotations

__all__ = ["ModelError"]


class ModelError(Exception):
    """Base class of every error about a user's model; the message names the model part."""
