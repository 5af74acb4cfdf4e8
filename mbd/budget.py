"""Size estimates before allocation: one memory budget, one disk check, one refusal.

Commands estimate what a request will allocate (a simulation's result, a sweep's runs, a
sampled trajectory) and call :func:`check_memory` before allocating it; what streams to
a file calls :func:`check_disk`.  A refusal is a :class:`TooLarge` error that gives the
estimate, the limit and a way out (a coarser step, a shorter run, a smaller sweep,
streaming to disk), instead of an allocation that the kernel answers by killing the
process.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from mbd.errors import MbdError

__all__ = ["TooLarge", "check_disk", "check_memory", "format_bytes", "memory_budget"]


class TooLarge(MbdError, ValueError):
    """A request whose estimated size exceeds what this machine can hold."""


def format_bytes(n: float) -> str:
    """``1536`` -> ``'1.5 KiB'``; binary units up to EiB."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024:
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"


def memory_budget() -> int:
    """The largest single result a command allocates: half of the physical memory [bytes]."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError):  # not a POSIX sysconf: assume a small machine
        return 2 << 30


def check_memory(nbytes: float, what: str, way_out: str) -> None:
    """Raise :class:`TooLarge` when ``nbytes`` (an estimate) exceeds :func:`memory_budget`.

    ``what`` says what would be allocated (``"the result of 1e12 steps x 9 signals"``),
    ``way_out`` what to do instead.
    """
    budget = memory_budget()
    if not nbytes <= budget:  # also refuses an estimate that overflowed to inf or nan
        raise TooLarge(
            f"{what} needs about {format_bytes(nbytes)}, more than one result may take "
            f"({format_bytes(budget)}, half of this machine's memory); {way_out}"
        )


def check_disk(nbytes: float, path: str | Path, what: str, way_out: str) -> None:
    """Raise :class:`TooLarge` when ``nbytes`` exceed the free space where ``path`` goes
    (a device or a pipe such as ``/dev/null`` has no file system to fill)."""
    path = Path(path)
    if path.exists() and not path.is_file():
        return
    directory = path.parent
    while not directory.exists() and directory != directory.parent:
        directory = directory.parent
    free = shutil.disk_usage(directory).free
    if not nbytes <= free:
        raise TooLarge(
            f"{what} writes about {format_bytes(nbytes)} to '{path}', more than the "
            f"{format_bytes(free)} free on its file system; {way_out}"
        )
