"""A child process that must not outlive its parent asks the kernel to end it.

The request (``PR_SET_PDEATHSIG``, prctl(2)) covers only a parent alive when it is made:
a child checks ``os.getppid()`` after making it (see :mod:`mbd.hil.lifecycle` and
:mod:`mbd.models.modelica.rumoca_worker`).
"""

from __future__ import annotations

import ctypes
import signal

__all__ = ["die_with_parent"]

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(sig: int = signal.SIGTERM) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies; False where
    prctl(2) is not available (not Linux)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False
